//! The errors of learning, saving and loading.

use thiserror::Error;

/// What can go wrong in `vpush-learn`.
#[derive(Debug, Error)]
pub enum LearnError {
    /// A tensor operation failed (shapes, dtypes): a bug or a checkpoint of another architecture.
    #[error("tensor operation: {0}")]
    Candle(#[from] candle_core::Error),
    /// A configuration value is out of range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// A checkpoint or weight file is missing, malformed or of another architecture.
    #[error("checkpoint {path}: {why}")]
    Checkpoint {
        /// The file.
        path: String,
        /// What is wrong with it.
        why: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Training data is missing or inconsistent.
    #[error("data: {0}")]
    Data(String),
    /// A setting is out of its range; the error names it by its TOML path.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] vpush_env::EnvError),
    /// Viewpoint planning failed.
    #[error(transparent)]
    Plan(#[from] vpush_views::PlanError),
    /// The push stage failed.
    #[error(transparent)]
    Push(#[from] vpush_push::PushError),
    /// A dataset file is damaged or of another format.
    #[error(transparent)]
    Format(#[from] vpush_formats::FormatError),
    /// The map failed.
    #[error(transparent)]
    Map(#[from] vpush_map::MapError),
}

impl LearnError {
    pub(crate) fn checkpoint(path: &std::path::Path, why: impl std::fmt::Display) -> Self {
        Self::Checkpoint {
            path: path.display().to_string(),
            why: why.to_string(),
        }
    }

    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.display().to_string(),
            source,
        }
    }
}
