//! The scene as labelled solid primitives in the world frame: what both renderers draw.

use glam::{Affine3A, Quat, Vec3};

use crate::{CameraConfig, ObjectShape, Scene, LABEL_ROBOT};

/// A labelled solid: the shelf's static boxes and every object.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Primitive {
    pub shape: ObjectShape,
    pub position_m: Vec3,
    pub orientation: Quat,
    pub label: u16,
}

impl Primitive {
    pub fn world_from_object(&self) -> Affine3A {
        Affine3A::from_rotation_translation(self.orientation, self.position_m)
    }

    /// The same solid expressed in another frame: `frame_from_here * self`.
    pub fn transformed(&self, frame_from_here: &Affine3A) -> Self {
        let rotation = Quat::from_mat3a(&frame_from_here.matrix3);
        Self {
            position_m: frame_from_here.transform_point3(self.position_m),
            orientation: (rotation * self.orientation).normalize(),
            ..*self
        }
    }
}

/// The gripper's boxes in the camera frame (empty when the gripper is disabled).
pub(crate) fn gripper_primitives(camera: &CameraConfig) -> Vec<Primitive> {
    if !camera.gripper.enabled {
        return Vec::new();
    }
    let camera_from_tool = camera.tool_from_camera().inverse();
    camera
        .gripper
        .parts
        .iter()
        .map(|part| {
            Primitive {
                shape: ObjectShape::Box {
                    size_m: part.size_m,
                },
                position_m: Vec3::from(part.centre_m),
                orientation: Quat::IDENTITY,
                label: LABEL_ROBOT,
            }
            .transformed(&camera_from_tool)
        })
        .collect()
}

/// Every solid of a scene.
pub(crate) fn scene_primitives(scene: &Scene) -> Vec<Primitive> {
    let shelf = scene
        .shelf
        .static_parts()
        .into_iter()
        .map(|part| Primitive {
            shape: ObjectShape::Box {
                size_m: (2.0 * part.half_extents_m).to_array(),
            },
            position_m: part.centre_m,
            orientation: Quat::IDENTITY,
            label: part.label,
        });
    let objects = scene.objects.iter().enumerate().map(|(i, o)| Primitive {
        shape: o.shape,
        position_m: o.position(),
        orientation: o.orientation(),
        label: Scene::object_label(i),
    });
    shelf.chain(objects).collect()
}

/// World triangles of a primitive (cylinders as prisms with `segments` sides), appended to `out`.
pub(crate) fn triangulate(primitive: &Primitive, segments: u32, out: &mut Vec<([Vec3; 3], u16)>) {
    let m = primitive.world_from_object();
    let label = primitive.label;
    let mut push = |a: Vec3, b: Vec3, c: Vec3| {
        out.push((
            [
                m.transform_point3(a),
                m.transform_point3(b),
                m.transform_point3(c),
            ],
            label,
        ));
    };
    match primitive.shape {
        ObjectShape::Box { size_m } => {
            let h = 0.5 * Vec3::from(size_m);
            let corner = |i: usize| {
                Vec3::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                )
            };
            // Each face as two triangles over its four corners (winding is irrelevant: nothing is culled).
            const FACES: [[usize; 4]; 6] = [
                [0, 1, 3, 2],
                [4, 5, 7, 6],
                [0, 1, 5, 4],
                [2, 3, 7, 6],
                [0, 2, 6, 4],
                [1, 3, 7, 5],
            ];
            for f in FACES {
                push(corner(f[0]), corner(f[1]), corner(f[2]));
                push(corner(f[0]), corner(f[2]), corner(f[3]));
            }
        }
        ObjectShape::Cylinder { radius_m, height_m } => {
            let hz = 0.5 * height_m;
            let n = segments.max(3);
            let ring = |k: u32, z: f32| {
                let a = std::f32::consts::TAU * k as f32 / n as f32;
                Vec3::new(radius_m * a.cos(), radius_m * a.sin(), z)
            };
            for k in 0..n {
                let (b0, b1) = (ring(k, -hz), ring(k + 1, -hz));
                let (t0, t1) = (ring(k, hz), ring(k + 1, hz));
                push(b0, b1, t1);
                push(b0, t1, t0);
                push(Vec3::new(0.0, 0.0, hz), t0, t1);
                push(Vec3::new(0.0, 0.0, -hz), b1, b0);
            }
        }
    }
}
