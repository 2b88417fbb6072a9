//! A proxy for the robot's wrist (camera housing and gripper) until the arm model lands: a pose whose proxy
//! intersects the shelf or an object is a collision.

use parry3d::math::Pose;
use parry3d::shape::{Cuboid, SharedShape};
use vpush_sim::{CameraConfig, Scene, ToolTipPose};

use crate::PlanError;

/// Camera housing of a RealSense D405: 42 x 42 x 23 mm.
const CAMERA_HOUSING_M: [f32; 3] = [0.042, 0.042, 0.023];

/// The wrist proxy and the scene it may hit.
pub struct CollisionProxy {
    /// Boxes in the tool-tip frame: (half extents, centre).
    parts: Vec<(Cuboid, glam::Vec3, String)>,
    obstacles: Vec<(SharedShape, Pose, String)>,
}

impl CollisionProxy {
    /// The proxy of a camera configuration (housing at the camera, the gripper's boxes) against a scene.
    pub fn new(scene: &Scene, camera: &CameraConfig) -> Self {
        let mut parts = vec![(
            Cuboid::new(0.5 * glam::Vec3::from(CAMERA_HOUSING_M)),
            glam::Vec3::new(0.0, camera.mount_up_m, -camera.mount_back_m),
            "camera".to_string(),
        )];
        for part in &camera.gripper.parts {
            parts.push((
                Cuboid::new(0.5 * glam::Vec3::from(part.size_m)),
                glam::Vec3::from(part.centre_m),
                part.name.clone(),
            ));
        }
        let mut obstacles: Vec<(SharedShape, Pose, String)> = scene
            .shelf
            .static_parts()
            .iter()
            .map(|p| {
                (
                    SharedShape::cuboid(p.half_extents_m.x, p.half_extents_m.y, p.half_extents_m.z),
                    Pose::from_translation(p.centre_m),
                    p.name.to_string(),
                )
            })
            .collect();
        for (i, o) in scene.objects.iter().enumerate() {
            obstacles.push((
                o.shape.parry_shape().0,
                o.shape.parry_pose(o.position(), o.orientation()),
                format!("object {i} ({})", o.name),
            ));
        }
        Self { parts, obstacles }
    }

    /// What the wrist would hit at a tool-tip pose, if anything, as "gripper hits board".
    pub fn check(&self, tool: &ToolTipPose) -> Result<Option<String>, PlanError> {
        let world_from_tool = tool.world_from_tool()?;
        let rotation = tool.rotation();
        for (shape, centre, part) in &self.parts {
            let pose = Pose::from_parts(world_from_tool.transform_point3(*centre), rotation);
            for (obstacle, obstacle_pose, name) in &self.obstacles {
                let hit = parry3d::query::intersection_test(
                    &pose,
                    shape,
                    obstacle_pose,
                    obstacle.as_ref(),
                )
                .map_err(|_| {
                    PlanError::InvalidConfig("unsupported shape pair in collision check".into())
                })?;
                if hit.intersecting {
                    return Ok(Some(format!("{part} hits {name}")));
                }
            }
        }
        Ok(None)
    }
}
