//! The error type of the arm crate.

use thiserror::Error;

/// What can go wrong when moving the arm.
#[derive(Debug, Error)]
pub enum ArmError {
    /// A setting is out of its range; [`vpush_core::SettingError::setting`] names it by its TOML path.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// No joint solution within the limits reaches the pose.
    #[error("unreachable: {0}")]
    Unreachable(String),
    /// The motion planner found no collision-free path in its budget.
    #[error("no collision-free path: {0}")]
    NoPath(String),
    /// Bad numbers in a configuration or a request.
    #[error("invalid input: {0}")]
    InvalidInput(String),
}
