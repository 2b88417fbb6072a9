//! Push selection: where a push may start and in which direction ([`propose_pushes`]), the map crop a push
//! scorer sees ([`push_map`]), the scorers ([`PushScorer`]) and the viewpoint-push pipeline ([`run_pipeline`]).

mod evaluate;
mod pipeline;
mod proposal;
mod push_map;
mod scorer;

pub use evaluate::{evaluate_pushes, PushEvalReport, PushEvalSetup, PushMethodSummary};
pub use pipeline::{run_pipeline, PipelineConfig, PipelineOutcome, PushRecord};
pub use proposal::{propose_pushes, PushProposal, PushProposalConfig};
pub use push_map::{push_map, PushMap, PushMapConfig, PUSH_MAP_CHANNELS};
pub use scorer::{PushScorer, RandomPushScorer};
