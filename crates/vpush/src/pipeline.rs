//! The stages the commands share: get a scene (sampled or from a file), then map it from the 3P views.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use vpush_map::{DepthImage, OccupancyHeightMap};
use vpush_plan::{ArmInScene, MoveOutcome};
use vpush_sim::{
    frame_seed, sample_scene, scan_view_with_robot, settle, Renderer, Scene, ViewRecord,
};

use crate::config::VpushConfig;

/// A scene and how it came to be.
pub struct PreparedScene {
    /// The scene, at rest.
    pub scene: Scene,
    /// `"sampled"` or the file it was read from.
    pub source: String,
    /// Wall time of sampling or loading and settling, milliseconds.
    pub prepare_ms: f64,
}

/// Samples the scene of `seed`, or reads `scene_file` (settling it when it says it is not at rest).
pub fn prepare_scene(
    config: &VpushConfig,
    seed: u64,
    scene_file: Option<&Path>,
) -> Result<PreparedScene> {
    let t0 = Instant::now();
    let (scene, source) = match scene_file {
        None => {
            let scene = sample_scene(seed, &config.shelf, &config.scene, &config.physics)
                .with_context(|| format!("sampling the scene of seed {seed}"))?;
            (scene, "sampled".to_string())
        }
        Some(path) => {
            let text = read_bounded(path, MAX_SCENE_FILE_BYTES, "scene")?;
            let mut scene = Scene::from_json(&text)
                .with_context(|| format!("scene file {}", path.display()))?;
            if !scene.shelf.same_as(&config.shelf) {
                bail!(
                    "scene file {}: its shelf ({:?}) is not the configured [shelf] ({:?}) that the map's region is set for; use a config with the scene's shelf",
                    path.display(),
                    scene.shelf,
                    config.shelf
                );
            }
            if !scene.settled {
                let report = settle(&mut scene, &config.physics)?;
                if !report.dropped.is_empty() {
                    bail!(
                        "scene file {}: objects {:?} fall over or off the board when settled",
                        path.display(),
                        report.dropped
                    );
                }
            }
            (scene, path.display().to_string())
        }
    };
    Ok(PreparedScene {
        scene,
        source,
        prepare_ms: t0.elapsed().as_secs_f64() * 1e3,
    })
}

/// Largest scene file read: a shelf of 200 objects is a few tens of kilobytes.
const MAX_SCENE_FILE_BYTES: u64 = 16 << 20;

/// Reads a text file of at most `max_bytes` (a larger one is refused before it is read into memory).
pub fn read_bounded(path: &Path, max_bytes: u64, what: &str) -> Result<String> {
    let bytes = std::fs::metadata(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?
        .len();
    if bytes > max_bytes {
        bail!(
            "{what} {} has {bytes} bytes, more than the {max_bytes} a {what} file may have",
            path.display()
        );
    }
    std::fs::read_to_string(path).with_context(|| format!("cannot read {what} {}", path.display()))
}

/// One initial view: how the arm got there, and what it saw.
pub struct ThreePView {
    /// How the move ended.
    pub outcome: MoveOutcome,
    /// What the view saw, when the arm got there.
    pub record: Option<ViewRecord>,
}

/// A scene mapped from the initial views.
pub struct ThreePRun {
    /// The map after the last view.
    pub map: OccupancyHeightMap,
    /// One entry per requested view.
    pub views: Vec<ThreePView>,
    /// The depth image of each view taken.
    pub images: Vec<DepthImage>,
}

/// Maps a scene from the configured initial views, moving the arm there from home (views it cannot reach are
/// skipped and reported); noise (when enabled) is seeded from `seed`.
pub fn run_three_p(config: &VpushConfig, scene: &Scene, seed: u64) -> Result<ThreePRun> {
    let renderer = Renderer::new(scene, &config.camera)?;
    let arm = ArmInScene::new(scene, &config.camera, config.env.motion.clone());
    let mut map = OccupancyHeightMap::new(config.map.clone())?;
    let (mut views, mut images) = (Vec::new(), Vec::new());
    for (i, (outcome, joints)) in arm
        .move_through(&config.three_p.views, seed)?
        .into_iter()
        .enumerate()
    {
        let pose = config.three_p.views[i];
        let record = if let MoveOutcome::Reached { .. } = outcome {
            let (record, image) = scan_view_with_robot(
                &renderer,
                &mut map,
                &pose,
                &arm.robot_capsules(&joints),
                frame_seed(seed, i),
            )?;
            images.push(image);
            Some(record)
        } else {
            None
        };
        views.push(ThreePView { outcome, record });
    }
    Ok(ThreePRun { map, views, images })
}
