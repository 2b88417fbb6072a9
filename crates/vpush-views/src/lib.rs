//! # vpush-views: deciding where to look next
//!
//! Predicted information gain of candidate views through the map's 2.5D column model ([`score_views`]), the
//! candidate views every baseline chooses from ([`sample_candidates`]), the planner interface
//! ([`ViewpointPlanner`]) and its baselines ([`RandomPlanner`], [`Rse`], [`Gmc`]), and a planner through an
//! episode of the environment ([`run_episode`], [`run_views`]).

#![warn(missing_docs)]

mod episode;
mod error;
mod gain;
mod planner;
mod planners;

pub use episode::{
    check_probe_budget, make_planner, plan_next, run_episode, run_views, EpisodeOutcome,
    EpisodeTimings, ViewMetrics, MAX_PROBE_RAYS_PER_STEP, PLANNER_NAMES,
};
pub use error::PlanError;
pub use gain::{score_view, score_views, score_views_at_rates, GainConfig, ViewRays, ViewScore};
pub use planner::{
    best_by, open_candidates, sample_candidates, Candidate, PlanContext, PlannedView,
    ViewpointPlanner,
};
pub use planners::{Gmc, Oracle, RandomPlanner, Rse};
