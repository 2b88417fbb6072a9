//! The error type of the planning crate.

use thiserror::Error;

/// Everything that can go wrong when planning or stepping the environment.
#[derive(Debug, Error)]
pub enum PlanError {
    /// An action with NaN, infinite or out-of-range values.
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// A configuration value out of range.
    #[error("invalid planning configuration: {0}")]
    InvalidConfig(String),
    /// `step` before `reset`, or after the episode ended.
    #[error("environment: {0}")]
    State(String),
    /// From the simulator.
    #[error(transparent)]
    Sim(#[from] vpush_sim::SimError),
    /// A planner failed (a learned planner's network, for example).
    #[error("planner: {0}")]
    Planner(String),
    /// From the map.
    #[error(transparent)]
    Map(#[from] vpush_map::MapError),
}

impl From<vpush_core::SettingError> for PlanError {
    fn from(e: vpush_core::SettingError) -> Self {
        Self::InvalidConfig(e.to_string())
    }
}
