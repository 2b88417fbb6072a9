//! The errors of the environment.

use thiserror::Error;

/// What can go wrong building a setup, scanning a view or stepping the environment.
#[derive(Debug, Error)]
pub enum EnvError {
    /// A setting is out of its range; the error names it by its TOML path.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// An action value is NaN or outside [-1, 1].
    #[error("invalid action: value {index} is {value}, outside [-1, 1]")]
    InvalidAction {
        /// Which of the five values.
        index: usize,
        /// What it was.
        value: f32,
    },
    /// Sections of the configuration that must agree do not.
    #[error("inconsistent configuration: {0}")]
    Inconsistent(String),
    /// A call out of order (a step before a reset, a step after the end).
    #[error("environment: {0}")]
    State(&'static str),
    /// From the simulator.
    #[error(transparent)]
    Sim(#[from] vpush_sim::SimError),
    /// From the map.
    #[error(transparent)]
    Map(#[from] vpush_map::MapError),
    /// From the arm.
    #[error(transparent)]
    Arm(#[from] vpush_arm::ArmError),
}
