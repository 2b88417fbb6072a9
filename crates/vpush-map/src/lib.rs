//! # vpush-map: the 2.5D occupancy height map
//!
//! The map a shelf-mapping robot builds from depth images: square cells over the board, each with OctoMap
//! log-odds of occupancy, an observed count, the maximum measured height and the label of the highest hit.
//! From it come the quantities the planners optimise: h(M) (the unknown fraction of the evaluation region),
//! information gain, coverage and the centre of the largest unknown region.
//!
//! The crate knows nothing about simulation: [`OccupancyHeightMap::integrate`] takes a [`DepthImage`],
//! [`PinholeIntrinsics`] and a `world_from_camera` transform, so frames from a real camera go through the same
//! code as rendered ones.
//!
//! ```
//! use glam::{Affine3A, Mat3, Vec3};
//! use vpush_map::{DepthImage, MapConfig, OccupancyHeightMap, PinholeIntrinsics};
//!
//! let intrinsics = PinholeIntrinsics::from_vertical_fov(160, 120, 58f32.to_radians())?;
//! // A camera 40 cm above the board, looking straight down.
//! let world_from_camera =
//!     Affine3A::from_mat3_translation(Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z), Vec3::new(0.0, 0.9, 1.315));
//! let frame = DepthImage::new(160, 120, vec![0.4; 160 * 120], None)?;
//! let mut map = OccupancyHeightMap::new(MapConfig::default())?;
//! map.integrate(&frame, &intrinsics, &world_from_camera)?;
//! assert!(map.coverage() > 0.5);
//! # Ok::<(), vpush_map::MapError>(())
//! ```

#![warn(missing_docs)]

mod config;
mod depth_image;
mod error;
pub mod export;
mod grid;
mod integrate;
mod intrinsics;
mod map;
mod raymarch;
mod region;

pub use config::{HeightUpdate, MapConfig};
pub use depth_image::{DepthImage, LABEL_NONE};
pub use error::MapError;
pub use grid::{CellRect, GridGeometry};
pub use integrate::{FrameIntegration, FrameScratch, RevealCounter};
pub use intrinsics::PinholeIntrinsics;
pub use map::{
    information_gain, probability_of_log_odds, CellRecord, CellState, OccupancyHeightMap,
    StateCounts,
};
pub use raymarch::{CellVisit, ColumnTable, RayEnd, TableWalk, UnknownRun};
pub use region::UnknownRegion;
