//! The errors of grasp planning.

use thiserror::Error;

/// What can go wrong planning or checking a grasp.
#[derive(Debug, Error)]
pub enum GraspError {
    /// A setting out of its range.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// From the simulator.
    #[error(transparent)]
    Sim(#[from] vpush_sim::SimError),
    /// From the environment (the arm in the scene).
    #[error(transparent)]
    Env(#[from] vpush_env::EnvError),
}
