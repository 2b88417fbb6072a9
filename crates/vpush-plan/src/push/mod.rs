//! Push selection: where a push may start and in which direction ([`propose_pushes`]), the map crop a push
//! scorer sees ([`push_map`]), what a push does when simulated ([`PushTrial`], [`LabelRule`]) and its storage
//! ([`PushDatasetWriter`]), the scorers ([`PushScorer`]) and the viewpoint-push pipeline ([`run_pipeline`]).

pub(crate) mod arm_path;
mod dataset;
mod evaluate;
mod measure;
mod pipeline;
mod proposal;
mod push_map;
mod scorer;

pub use arm_path::{
    arm_can_push, executable_pushes, plan_push_approach, push_tool_poses, PushArmConfig,
};
pub use dataset::{
    PushDatasetHeader, PushDatasetReader, PushDatasetWriter, PushSample, PUSH_DATASET_MAGIC,
};
pub use evaluate::{evaluate_pushes, PushEvalReport, PushEvalSetup, PushMethodSummary};
pub use measure::{measure_scene_pushes, LabelRule, PushMeasurement, PushSanity, PushTrial};
pub use pipeline::{run_pipeline, run_view_phase, PipelineConfig, PipelineOutcome, PushRecord};
pub use proposal::{propose_pushes, PushProposal, PushProposalConfig};
pub use push_map::{push_map, PushMap, PushMapConfig, PUSH_MAP_CHANNELS};
pub use scorer::{PushScorer, RandomPushScorer};
