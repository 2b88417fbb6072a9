//! # vpush-push: pushing what hides the shelf
//!
//! Where a push may start and in which direction ([`propose_pushes`]), which of those the arm can execute
//! ([`executable_pushes`]), the map crop a push scorer sees ([`push_map`]), the scorers ([`PushScorer`]; [`LookaheadPushScorer`] looks one push ahead in the map), the
//! push in physics ([`execute_push`]), what a push does when simulated and whether it is a good one
//! ([`PushTrial`], [`LabelRule`]), the viewpoint-push pipeline ([`run_pipeline`]) and the same one push at a time, for an agent that
//! chooses the pushes ([`PushEnv`]).

#![warn(missing_docs)]

mod arm_path;
mod error;
mod execute;
mod lookahead;
mod measure;
mod pipeline;
mod proposal;
mod push_env;
mod push_map;
mod pusher;
mod scorer;

pub use arm_path::{
    arm_can_push, executable_pushes, plan_push_approach, push_tool_poses, PushArmConfig,
};
pub use error::PushError;
pub use execute::{
    execute_push, execute_push_traced, push_in_env, PushCommand, PushConfig, PushOutcome,
    PushTrace, TracedPart,
};
pub use lookahead::{LookaheadConfig, LookaheadPushScorer, PushForecast};
pub use measure::{
    measure_scene_pushes, LabelRule, PushMeasurement, PushSample, PushSanity, PushTrial,
    PushUtility,
};
pub use pipeline::{
    episode_poses, prepare_views_after_push, run_first_views, run_pipeline, run_view_phase,
    PipelineConfig, PipelineOutcome, PipelineTimings, PushRecord,
};
pub use proposal::{propose_pushes, with_shorter_pushes, PushProposal, PushProposalConfig};
pub use push_env::{PushEnv, PushStep};
pub use push_map::{push_map, PushMap, PushMapConfig, PUSH_MAP_CHANNELS};
pub use pusher::{trapezoid_positions, Pusher, PusherBody};
pub use scorer::{
    best_value, BlendedPushScorer, PushContext, PushScorer, PushValue, RandomPushScorer,
};
