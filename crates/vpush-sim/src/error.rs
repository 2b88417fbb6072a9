//! The error type of the simulator crate.

use thiserror::Error;

/// Everything that can go wrong when building, loading, sampling, simulating or rendering a scene.
#[derive(Debug, Error)]
pub enum SimError {
    /// A setting is out of its range; [`vpush_core::SettingError::setting`] names it by its TOML path.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// A scene that cannot be a real shelf: overlapping objects, objects outside the shelf, bad numbers.
    #[error("invalid scene: {0}")]
    InvalidScene(String),
    /// A scene file that is not valid JSON or misses fields.
    #[error("cannot parse scene JSON: {0}")]
    SceneFormat(String),
    /// A configuration value out of its valid range.
    #[error("invalid simulator configuration: {0}")]
    InvalidConfig(String),
    /// The sampler could not place the requested objects.
    #[error("scene sampling failed: {0}")]
    Sampling(String),
    /// A camera or tool pose with non-finite values.
    #[error("invalid pose: {0}")]
    InvalidPose(String),
    /// An error from the map crate (intrinsics, depth images, integration).
    #[error(transparent)]
    Map(#[from] vpush_map::MapError),
}
