//! The error type of the arm crate.

use thiserror::Error;

/// What can go wrong when moving the arm.
#[derive(Debug, Error)]
pub enum ArmError {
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

impl From<vpush_core::SettingError> for ArmError {
    fn from(e: vpush_core::SettingError) -> Self {
        Self::InvalidInput(e.to_string())
    }
}
