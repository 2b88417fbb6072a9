//! # vpush-eval: fair comparisons
//!
//! One harness ([`Harness`]) runs every method on the same scenes in parallel, each scene from the same
//! [`vpush_env::Setup`]. On it, the comparison of viewpoint planners (the paper's Table I, [`evaluate_views`])
//! and of push scorers after a viewpoint planner (Table II, [`evaluate_pushes`]), summarised with standard
//! errors and paired t-tests ([`stats`], from `vpush-core`). Results and their timings are separate values
//! ([`ViewsReport`] beside [`ViewsTimings`], [`PushesReport`] beside [`PushesTimings`]), so two runs of the same
//! inputs give reports equal with `==`.

#![warn(missing_docs)]

mod error;
mod harness;
mod pushes;
mod views;

pub use error::EvalError;
pub use harness::{EpisodeSink, Harness, PairComparison, RecordedEpisode};
pub use pushes::{
    evaluate_pushes, run_push_scenes, PushMethodSummary, PushMethodTimings, PushRuns, PushesReport,
    PushesSetup, PushesTimings, ScorerFactory, ViewPlannerFactory,
};
pub use views::{
    evaluate_views, run_view_scenes, AccuracySummary, EvalConfig, MeanSe, MethodSummary,
    MethodTimings, PlannerFactory, ViewRuns, ViewStep, ViewsReport, ViewsTimings,
};
pub use vpush_core::stats;
