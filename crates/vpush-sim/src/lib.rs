//! # vpush-sim: the simulated shelf
//!
//! The world vpush maps: the shelf compartment ([`ShelfGeometry`]), YCB grocery objects ([`YCB_CATALOGUE`]),
//! seeded scene sampling settled with rapier3d ([`sample_scene`]), scenes as JSON ([`Scene`]), the wrist camera
//! ([`CameraConfig`], [`ToolTipPose`]) and depth/label rendering ([`Renderer`]). [`scan_views`] renders and
//! integrates a list of views into a [`vpush_map::OccupancyHeightMap`]; with [`THREE_P_VIEWS`] that is 3P.
//!
//! ```
//! use vpush_map::{MapConfig, OccupancyHeightMap};
//! use vpush_sim::{sample_scene, scan_views, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry, THREE_P_VIEWS};
//!
//! let scene = sample_scene(7, &ShelfGeometry::default(), &SceneSamplerConfig::default(), &PhysicsConfig::default())?;
//! let camera = CameraConfig { width: 160, height: 120, ..CameraConfig::default() };
//! let renderer = Renderer::new(&scene, &camera)?;
//! let mut map = OccupancyHeightMap::new(MapConfig::default())?;
//! let (views, _images) = scan_views(&renderer, &mut map, &THREE_P_VIEWS, 7)?;
//! assert_eq!(views.len(), 3);
//! assert!(map.coverage() > 0.2);
//! # Ok::<(), vpush_sim::SimError>(())
//! ```

#![warn(missing_docs)]

mod camera;
mod catalogue;
mod error;
mod physics;
mod push;
mod render;
mod sampling;
mod scan;
mod scene;
mod shape;
mod shelf;

pub use camera::{
    CameraConfig, DepthNoiseConfig, GripperConfig, GripperPart, RenderBackend, ToolTipPose,
    THREE_P_VIEWS,
};
pub use catalogue::{catalogue_item, CatalogueItem, YCB_CATALOGUE};
pub use error::SimError;
pub use physics::{dropped_objects, settle, PhysicsConfig, SceneWorld, SettleReport};
pub use push::{execute_push, PushCommand, PushConfig, PushOutcome};
pub use render::{apply_noise, Renderer, RobotCapsule, RENDER_NEAR_CLIP_M};
pub use sampling::{sample_scene, SceneSamplerConfig};
pub use scan::{frame_seed, scan_view, scan_view_with_robot, scan_views, ViewRecord};
pub use scene::{Scene, SceneObject, CONTAINMENT_TOLERANCE_M, OVERLAP_TOLERANCE_M};
pub use shape::ObjectShape;
pub use shelf::{
    ShelfGeometry, StaticPart, FIRST_OBJECT_LABEL, LABEL_BACK_WALL, LABEL_BOARD, LABEL_LEFT_WALL,
    LABEL_RIGHT_WALL, LABEL_ROBOT, LABEL_UPPER_BOARD,
};
