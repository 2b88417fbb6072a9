//! # vpush-sim: the simulated shelf
//!
//! The world vpush maps: the shelf compartment ([`ShelfGeometry`]), YCB grocery objects ([`YCB_CATALOGUE`]),
//! seeded scene sampling settled with rapier3d ([`sample_scene`]), scenes as JSON ([`Scene`]), rigid-body
//! physics with kinematic bodies ([`SceneWorld`]), the wrist camera ([`CameraConfig`], [`ToolTipPose`]) and
//! depth/label rendering ([`Renderer`]). Integrating what the camera sees into a map is `vpush-env`'s.
//!
//! ```
//! use vpush_sim::{sample_scene, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry, THREE_P_VIEWS};
//!
//! let scene = sample_scene(7, &ShelfGeometry::default(), &SceneSamplerConfig::default(), &PhysicsConfig::default())?;
//! let camera = CameraConfig { width: 160, height: 120, ..CameraConfig::default() };
//! let renderer = Renderer::new(&scene, &camera)?;
//! let world_from_camera = camera.world_from_camera(&THREE_P_VIEWS[0])?;
//! let image = renderer.capture_with_robot(&world_from_camera, &[], 7)?;
//! assert!(image.valid_pixel_count() > 1000);
//! # Ok::<(), vpush_sim::SimError>(())
//! ```

#![warn(missing_docs)]

mod camera;
mod catalogue;
mod error;
mod physics;
mod render;
mod sampling;
mod scene;
mod shape;
mod shelf;

pub use camera::{
    CameraConfig, DepthNoiseConfig, GripperConfig, GripperPart, RenderBackend, ToolTipPose,
    THREE_P_VIEWS,
};
pub use catalogue::{catalogue_hint, catalogue_item, CatalogueItem, YCB_CATALOGUE};
pub use error::SimError;
pub use physics::{
    dropped_objects, settle, FingerMount, ForceFinger, FrictionChoice, KinematicBody,
    KinematicPart, KinematicShape, PhysicsConfig, SceneWorld, SettleReport,
};
pub use render::{apply_noise, Renderer, RobotCapsule, RENDER_NEAR_CLIP_M};
pub use sampling::{sample_scene, SceneSamplerConfig};
pub use scene::{Scene, SceneObject, CONTAINMENT_TOLERANCE_M, OVERLAP_TOLERANCE_M};
pub use shape::ObjectShape;
pub use shelf::{
    ShelfGeometry, StaticPart, FIRST_OBJECT_LABEL, LABEL_BACK_WALL, LABEL_BOARD, LABEL_LEFT_WALL,
    LABEL_RIGHT_WALL, LABEL_ROBOT, LABEL_UPPER_BOARD,
};
