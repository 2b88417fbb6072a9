//! Object shapes: upright boxes and cylinders, in the object's own frame (centre at the origin, z up).

use std::f32::consts::FRAC_PI_2;

use glam::{Quat, Vec3};
use parry3d::math::Pose;
use parry3d::shape::{Cuboid, Cylinder, SharedShape};
use serde::{Deserialize, Serialize};

use crate::SimError;

/// The geometry of an object, centred on its frame's origin.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectShape {
    /// A box with full side lengths along the object's x, y and z.
    Box {
        /// Full side lengths, metres.
        size_m: [f32; 3],
    },
    /// A cylinder whose axis is the object's z.
    Cylinder {
        /// Radius, metres.
        radius_m: f32,
        /// Full height, metres.
        height_m: f32,
    },
}

impl ObjectShape {
    /// Checks that the dimensions are finite and of shelf-object size (1 mm to 1 m).
    pub fn validate(&self) -> Result<(), SimError> {
        let dims: Vec<f32> = match self {
            Self::Box { size_m } => size_m.to_vec(),
            Self::Cylinder { radius_m, height_m } => vec![*radius_m, *height_m],
        };
        if dims.iter().all(|d| d.is_finite() && *d >= 1e-3 && *d < 1.0) {
            Ok(())
        } else {
            Err(SimError::InvalidScene(format!(
                "shape dimensions must be in [0.001, 1) m, got {self:?}"
            )))
        }
    }

    /// Full height along the object's z.
    pub fn height_m(&self) -> f32 {
        match self {
            Self::Box { size_m } => size_m[2],
            Self::Cylinder { height_m, .. } => *height_m,
        }
    }

    /// The parry shape, and the rotation from the object frame to the parry shape's frame (parry's cylinders
    /// stand along y, ours along z).
    pub fn parry_shape(&self) -> (SharedShape, Quat) {
        match *self {
            Self::Box { size_m } => (
                SharedShape::new(Cuboid::new(0.5 * Vec3::from(size_m))),
                Quat::IDENTITY,
            ),
            Self::Cylinder { radius_m, height_m } => (
                SharedShape::new(Cylinder::new(0.5 * height_m, radius_m)),
                Quat::from_rotation_x(FRAC_PI_2),
            ),
        }
    }

    /// The pose of the parry shape for an object at `world_from_object`.
    pub fn parry_pose(&self, position_m: Vec3, orientation: Quat) -> Pose {
        let (_, object_from_shape) = self.parry_shape();
        Pose::from_parts(position_m, orientation * object_from_shape)
    }

    /// Axis-aligned world bounding box of the shape at a pose, as (min, max).
    pub fn world_aabb(&self, position_m: Vec3, orientation: Quat) -> (Vec3, Vec3) {
        let (shape, _) = self.parry_shape();
        let aabb = shape.compute_aabb(&self.parry_pose(position_m, orientation));
        (aabb.mins, aabb.maxs)
    }
}
