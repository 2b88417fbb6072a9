//! Ray casting against the exact parry shapes, one ray per pixel, rows in parallel.
//!
//! Slower than the rasteriser but free of tessellation: the reference the rasteriser is tested against.

use glam::Affine3A;
use parry3d::math::Pose;
use parry3d::query::Ray;
use parry3d::shape::SharedShape;
use rayon::prelude::*;
use vpush_map::{PinholeIntrinsics, LABEL_NONE};

use super::primitives::Primitive;

/// A parry shape at its world pose, with the label it renders as.
pub(crate) struct PlacedShape {
    shape: SharedShape,
    pose: Pose,
    label: u16,
}

pub(crate) fn placed_shapes(primitives: &[Primitive]) -> Vec<PlacedShape> {
    primitives
        .iter()
        .map(|p| PlacedShape {
            shape: p.shape.parry_shape().0,
            pose: p.shape.parry_pose(p.position_m, p.orientation),
            label: p.label,
        })
        .collect()
}

/// Renders by casting a ray through every pixel centre. Rays start on the plane `near_m` in front of the
/// camera (the renderer passes its clip distance, as the rasteriser clips there).
pub(crate) fn raycast(
    shapes: [&[PlacedShape]; 2],
    k: &PinholeIntrinsics,
    near_m: f32,
    far_m: f32,
    world_from_camera: &Affine3A,
    depth: &mut [f32],
    labels: &mut [u16],
) {
    let w = k.width as usize;
    let origin = glam::Vec3::from(world_from_camera.translation);
    depth
        .par_chunks_mut(w)
        .zip(labels.par_chunks_mut(w))
        .enumerate()
        .for_each(|(v, (depth_row, label_row))| {
            for u in 0..w {
                let ray_camera = k.ray_through_pixel(u as u32, v as u32);
                let dir = world_from_camera.transform_vector3(ray_camera);
                // Start on the near plane; the ray parameter is then depth - near along the optical axis.
                let ray = Ray::new(origin + dir * near_m, dir);
                let mut best = far_m - near_m;
                let mut label = LABEL_NONE;
                for s in shapes.iter().flat_map(|list| list.iter()) {
                    if let Some(t) = s.shape.cast_ray(&s.pose, &ray, best, false) {
                        if t < best {
                            best = t;
                            label = s.label;
                        }
                    }
                }
                if label == LABEL_NONE {
                    depth_row[u] = 0.0;
                } else {
                    depth_row[u] = best + near_m;
                }
                label_row[u] = label;
            }
        });
}
