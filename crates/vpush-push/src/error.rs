//! The errors of the push stage.

use thiserror::Error;

/// What can go wrong proposing, scoring, planning or executing a push.
#[derive(Debug, Error)]
pub enum PushError {
    /// A setting is out of its range; the error names it by its TOML path.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// A push map whose bytes do not fit its geometry.
    #[error("push map: {0}")]
    PushMap(String),
    /// A scorer failed or returned something unusable.
    #[error("push scorer: {0}")]
    Scorer(String),
    /// A push chosen that is not among those offered.
    #[error("invalid push: {0}")]
    InvalidPush(String),
    /// From the environment.
    #[error(transparent)]
    Env(#[from] vpush_env::EnvError),
    /// From viewpoint planning.
    #[error(transparent)]
    Plan(#[from] vpush_views::PlanError),
    /// From the simulator.
    #[error(transparent)]
    Sim(#[from] vpush_sim::SimError),
    /// From the map.
    #[error(transparent)]
    Map(#[from] vpush_map::MapError),
}
