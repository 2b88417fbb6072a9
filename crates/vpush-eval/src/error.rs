//! The errors of an evaluation.

use thiserror::Error;

/// What can go wrong running an evaluation.
#[derive(Debug, Error)]
pub enum EvalError {
    /// A setting is out of its range; the error names it by its TOML path.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// An evaluation with nothing to compare (no method, no scene, no push length).
    #[error("nothing to evaluate: {0}")]
    Empty(&'static str),
    /// Parts of an evaluation that do not belong together (shards of different runs).
    #[error("{0}")]
    Mismatch(String),
    /// From the environment (a scene that cannot be sampled, rendered or mapped).
    #[error(transparent)]
    Env(#[from] vpush_env::EnvError),
    /// From viewpoint planning.
    #[error(transparent)]
    Plan(#[from] vpush_views::PlanError),
    /// From the push stage.
    #[error(transparent)]
    Push(#[from] vpush_push::PushError),
    /// Recording an episode.
    #[error("recording episode {method} of seed {seed}: {why}")]
    Record {
        /// The method.
        method: String,
        /// The scene's seed.
        seed: u64,
        /// What went wrong.
        why: String,
    },
}
