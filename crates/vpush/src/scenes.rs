//! Where a command's scene comes from: sampled from a seed, or read from a scene file.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use vpush_env::Setup;
use vpush_sim::Scene;

use crate::input::read_bounded;

/// A scene and how it came to be.
pub struct PreparedScene {
    /// The scene, at rest.
    pub scene: Scene,
    /// `"sampled"` or the file it was read from.
    pub source: String,
    /// Wall time of sampling or loading and settling, milliseconds.
    pub prepare_ms: f64,
}

/// Largest scene file read: a shelf of 200 objects is a few tens of kilobytes.
const MAX_SCENE_FILE_BYTES: u64 = 16 << 20;

/// Samples the scene of `seed`, or reads `scene_file` (its shelf must be the setup's; settled when it says it
/// is not at rest).
pub fn prepare_scene(setup: &Setup, seed: u64, scene_file: Option<&Path>) -> Result<PreparedScene> {
    let t0 = Instant::now();
    let (scene, source) = match scene_file {
        None => {
            let scene = setup
                .sample_scene(seed)
                .with_context(|| format!("sampling the scene of seed {seed}"))?;
            (scene, "sampled".to_string())
        }
        Some(path) => {
            let text = read_bounded(path, MAX_SCENE_FILE_BYTES, "scene")?;
            let scene = Scene::from_json(&text)
                .with_context(|| format!("scene file {}", path.display()))?;
            let scene = setup
                .adopt_scene(scene)
                .with_context(|| format!("scene file {}", path.display()))?;
            (scene, path.display().to_string())
        }
    };
    Ok(PreparedScene {
        scene,
        source,
        prepare_ms: t0.elapsed().as_secs_f64() * 1e3,
    })
}
