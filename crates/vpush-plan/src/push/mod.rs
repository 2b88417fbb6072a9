//! Push selection: where a push may start and in which direction ([`propose_pushes`]), and the map crop a push
//! scorer sees ([`push_map`]).

mod proposal;
mod push_map;

pub use proposal::{propose_pushes, PushProposal, PushProposalConfig};
pub use push_map::{push_map, PushMap, PushMapConfig, PUSH_MAP_CHANNELS};
