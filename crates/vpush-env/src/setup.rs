//! One consistent world: shelf, scene sampling, physics, camera, map, initial views and environment, built
//! and checked once from the sections of one configuration.

use serde::{Deserialize, Serialize};
use vpush_core::setting::check;
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, settle, CameraConfig, PhysicsConfig, Renderer, Scene, SceneSamplerConfig,
    ShelfGeometry, ToolTipPose, THREE_P_VIEWS,
};

use crate::{ArmInScene, EnvConfig, EnvError};

/// The initial views.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ThreePConfig {
    /// Tool-tip poses scanned in order before any planner runs.
    pub views: Vec<ToolTipPose>,
}

impl Default for ThreePConfig {
    fn default() -> Self {
        Self {
            views: THREE_P_VIEWS.to_vec(),
        }
    }
}

/// The sections a [`Setup`] is built from, each one TOML section of the configuration.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SetupConfig {
    /// The shelf compartment; the map's board height and evaluation region are taken from it.
    pub shelf: ShelfGeometry,
    /// Scene sampling.
    pub scene: SceneSamplerConfig,
    /// Physics.
    pub physics: PhysicsConfig,
    /// The wrist camera and the gripper beside it.
    pub camera: CameraConfig,
    /// The map (its board height and evaluation region are overwritten from the shelf).
    pub map: MapConfig,
    /// The initial views.
    pub three_p: ThreePConfig,
    /// The environment: action space, reward, termination, arm motion.
    pub env: EnvConfig,
}

/// A checked, consistent world. It can only be built through [`Setup::new`], so whoever holds one holds sections
/// that are each in range and agree with each other: the map's board is the shelf's board, its evaluation
/// region the shelf's interior.
#[derive(Clone, Debug, PartialEq)]
pub struct Setup {
    config: SetupConfig,
}

impl Setup {
    /// Checks every section (errors name the setting by its TOML path) and derives the map's board height and
    /// evaluation region from the shelf.
    pub fn new(mut config: SetupConfig) -> Result<Self, EnvError> {
        config.shelf.validate()?;
        config.scene.validate()?;
        config.physics.validate()?;
        config.camera.validate()?;
        let shelf = &config.shelf;
        let inside =
            |inner: [f32; 2], outer: [f32; 2]| inner[0] >= outer[0] && inner[1] <= outer[1];
        if !inside(shelf.interior_x_m, config.map.x_range_m)
            || !inside(shelf.interior_y_m, config.map.y_range_m)
        {
            return Err(EnvError::Inconsistent(format!(
                "the shelf's interior shelf.interior_x_m = {:?}, shelf.interior_y_m = {:?} is the map's evaluation region and must lie inside the map's extent map.x_range_m = {:?}, map.y_range_m = {:?}",
                shelf.interior_x_m, shelf.interior_y_m, config.map.x_range_m, config.map.y_range_m
            )));
        }
        config.map.board_top_z_m = shelf.board_top_z_m;
        config.map.evaluation_x_m = shelf.interior_x_m;
        config.map.evaluation_y_m = shelf.interior_y_m;
        config.map.validate()?;
        config.env.validate()?;
        check("three_p.views", config.three_p.views.len(), 1, 64)?;
        for (i, view) in config.three_p.views.iter().enumerate() {
            for (field, value, limit) in [
                ("x_m", view.x_m, 3.0),
                ("y_m", view.y_m, 3.0),
                ("z_m", view.z_m, 3.0),
                ("yaw_deg", view.yaw_deg, 180.0),
                ("pitch_deg", view.pitch_deg, 180.0),
            ] {
                check(&format!("three_p.views[{i}].{field}"), value, -limit, limit)?;
            }
        }
        Ok(Self { config })
    }

    /// The shelf.
    pub fn shelf(&self) -> &ShelfGeometry {
        &self.config.shelf
    }

    /// Scene sampling.
    pub fn sampler(&self) -> &SceneSamplerConfig {
        &self.config.scene
    }

    /// Physics.
    pub fn physics(&self) -> &PhysicsConfig {
        &self.config.physics
    }

    /// The camera.
    pub fn camera(&self) -> &CameraConfig {
        &self.config.camera
    }

    /// The map, with the shelf's board and interior.
    pub fn map(&self) -> &MapConfig {
        &self.config.map
    }

    /// The initial views.
    pub fn views_3p(&self) -> &[ToolTipPose] {
        &self.config.three_p.views
    }

    /// The environment.
    pub fn env(&self) -> &EnvConfig {
        &self.config.env
    }

    /// The sections it was built from (the map's derived fields filled in).
    pub fn config(&self) -> &SetupConfig {
        &self.config
    }

    /// The scene of a seed, sampled and settled.
    pub fn sample_scene(&self, seed: u64) -> Result<Scene, EnvError> {
        let c = &self.config;
        Ok(sample_scene(seed, &c.shelf, &c.scene, &c.physics)?)
    }

    /// Takes a scene from outside (a file): its shelf must be this setup's, since the map's region is set for
    /// it; one not at rest is settled, and one whose objects fall when settled is refused.
    pub fn adopt_scene(&self, mut scene: Scene) -> Result<Scene, EnvError> {
        if !scene.shelf.same_as(&self.config.shelf) {
            return Err(EnvError::Inconsistent(format!(
                "the scene's shelf ({:?}) is not the configured [shelf] ({:?}) that the map's region is set for; use a config with the scene's shelf",
                scene.shelf, self.config.shelf
            )));
        }
        if !scene.settled {
            let report = settle(&mut scene, &self.config.physics)?;
            if !report.dropped.is_empty() {
                return Err(EnvError::Inconsistent(format!(
                    "objects {:?} fall over or off the board when the scene is settled",
                    report.dropped
                )));
            }
        }
        Ok(scene)
    }

    /// The renderer of a scene with this camera.
    pub fn renderer(&self, scene: &Scene) -> Result<Renderer, EnvError> {
        Ok(Renderer::new(scene, &self.config.camera)?)
    }

    /// The arm among a scene, carrying this camera and gripper.
    pub fn arm(&self, scene: &Scene) -> ArmInScene {
        ArmInScene::new(scene, &self.config.camera, self.config.env.motion.clone())
    }

    /// An empty map.
    pub fn new_map(&self) -> Result<OccupancyHeightMap, EnvError> {
        Ok(OccupancyHeightMap::new(self.config.map.clone())?)
    }
}
