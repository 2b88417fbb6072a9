//! The error type of the core crate.

use thiserror::Error;

/// What can go wrong in the shared rules: a setting out of range, a seed range that wraps, an allocation
/// too large to attempt, a file that cannot be written durably, an output claimed by another run.
#[derive(Debug, Error)]
pub enum CoreError {
    /// A configuration value out of its interval.
    #[error(transparent)]
    Setting(#[from] crate::SettingError),
    /// A seed range or shard that does not fit in 64 bits or is empty where it must not be.
    #[error("seeds: {0}")]
    Seeds(String),
    /// A buffer too large to allocate; the message gives the estimate.
    #[error("{0}")]
    TooLarge(String),
    /// Reading, writing or syncing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The output is claimed by another run.
    #[error("{0}")]
    Locked(String),
}

impl CoreError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.display().to_string(),
            source,
        }
    }
}
