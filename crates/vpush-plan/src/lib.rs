//! # vpush-plan: deciding where to look next, and measuring how well it was decided
//!
//! The 5D viewpoint action ([`ActionSpace`]), a gym-style environment ([`ViewEnv`]: `reset` maps a scene from
//! 3P, `step` moves the camera, renders, integrates and rewards), predicted information gain of candidate views
//! through the map's 2.5D column model ([`score_views`]), the baselines behind one trait
//! ([`ViewpointPlanner`]: [`RandomPlanner`], [`Rse`], [`Gmc`]) and the paired evaluation harness
//! ([`evaluate`]) with standard errors and paired t-tests ([`stats`]).

#![warn(missing_docs)]

mod action;
mod env;
mod error;
mod eval;
mod gain;
mod planner;
mod planners;
mod push;
mod reach;
pub mod stats;

pub use action::ActionSpace;
pub use env::{
    EnvConfig, MapEncoder, RewardConfig, StepInfo, StepResult, TerminationConfig, TerminationRule,
    ViewEnv, ZeroEncoder, HOME_POSE, LATENT_LEN, OBSERVATION_LEN,
};
pub use error::PlanError;
pub use eval::{
    check_probe_budget, evaluate, make_planner, plan_next, run_episode, run_views, EpisodeOutcome,
    EvalConfig, EvalReport, EvalSetup, MethodSummary, PairComparison, PlannerFactory,
    MAX_PROBE_RAYS_PER_STEP, PLANNER_NAMES,
};
pub use gain::{score_view, score_views, GainConfig, ViewRays, ViewScore};
pub use planner::{sample_candidates, Candidate, PlanContext, PlannedView, ViewpointPlanner};
pub use planners::{Gmc, RandomPlanner, Rse};
pub use push::{
    arm_can_push, evaluate_pushes, executable_pushes, measure_scene_pushes, plan_push_approach,
    propose_pushes, push_map, push_tool_poses, run_pipeline, run_view_phase, LabelRule,
    PipelineConfig, PipelineOutcome, PushArmConfig, PushDatasetHeader, PushDatasetReader,
    PushDatasetWriter, PushEvalReport, PushEvalSetup, PushMap, PushMapConfig, PushMeasurement,
    PushMethodSummary, PushProposal, PushProposalConfig, PushRecord, PushSample, PushSanity,
    PushScorer, PushTrial, RandomPushScorer, PUSH_DATASET_MAGIC, PUSH_MAP_CHANNELS,
};
pub use reach::{scene_obstacles, tool_boxes, world_from_tip, ArmInScene, MoveOutcome};
