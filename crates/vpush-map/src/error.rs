//! The error type of the map crate.

use thiserror::Error;

/// Everything that can go wrong when building, updating or exporting a map.
///
/// Every variant says what was wrong with the input, so a caller can print it as one line.
#[derive(Debug, Error)]
pub enum MapError {
    /// A setting is out of its range; [`vpush_core::SettingError::setting`] names it by its TOML path.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// A configuration value is out of its valid range (for example a non-positive cell size).
    #[error("invalid map configuration: {0}")]
    InvalidConfig(String),
    /// Camera intrinsics that cannot describe a real pinhole camera.
    #[error("invalid camera intrinsics: {0}")]
    InvalidIntrinsics(String),
    /// A depth image whose buffers do not match its declared size or the intrinsics.
    #[error("invalid depth image: {0}")]
    InvalidDepthImage(String),
    /// A camera pose with non-finite entries.
    #[error("invalid camera pose: {0}")]
    InvalidPose(String),
    /// Writing an image or file failed.
    #[error("could not write {path}: {message}")]
    Io {
        /// The file that could not be written.
        path: String,
        /// What the operating system or encoder said.
        message: String,
    },
}
