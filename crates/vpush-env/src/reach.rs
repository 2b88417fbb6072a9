//! The arm in a scene: whether a tool-tip pose is a viewpoint the UR5 can take (inverse kinematics within the
//! limits, no collision at the goal), and the collision-free motion there.

use glam::{DAffine3, DVec3, Vec3};
use parry3d::math::Pose;
use parry3d::shape::SharedShape;
use serde::{Deserialize, Serialize};
use vpush_arm::{
    link_capsules, plan_motion, ArmCollisionModel, ArmError, Joints, MotionConfig, Obstacle,
    ToolBox, Ur5, HOME_JOINTS,
};
use vpush_sim::{CameraConfig, RobotCapsule, Scene, ToolTipPose};

use crate::EnvError;

/// `world_from_tip` of a tool-tip pose in f64 (the orientation convention of [`ToolTipPose::rotation`]).
pub fn world_from_tip(pose: &ToolTipPose) -> Result<DAffine3, EnvError> {
    pose.world_from_tool()?;
    Ok(DAffine3::from_rotation_translation(
        pose.rotation_f64(),
        DVec3::new(
            f64::from(pose.x_m),
            f64::from(pose.y_m),
            f64::from(pose.z_m),
        ),
    ))
}

/// How a requested move ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum MoveOutcome {
    /// The arm got there.
    Reached {
        /// The joint solution at the goal.
        joints: Joints,
        /// Joint-space length of the path, radians.
        path_length_rad: f64,
        /// Waypoints of the path.
        waypoints: usize,
    },
    /// No joint solution within the limits.
    Unreachable(String),
    /// The goal collides, or no collision-free path was found.
    Collision(String),
}

/// The UR5 among a scene's shelf and objects, with the camera and gripper at its tool tip.
pub struct ArmInScene {
    model: ArmCollisionModel,
    motion: MotionConfig,
}

/// The shelf's parts and the objects of a scene as obstacles.
pub fn scene_obstacles(scene: &Scene) -> Vec<Obstacle> {
    let mut out: Vec<Obstacle> = scene
        .shelf
        .static_parts()
        .iter()
        .map(|p| Obstacle {
            shape: SharedShape::cuboid(p.half_extents_m.x, p.half_extents_m.y, p.half_extents_m.z),
            pose: Pose::from_translation(p.centre_m),
            name: p.name.to_string(),
        })
        .collect();
    for (i, o) in scene.objects.iter().enumerate() {
        out.push(Obstacle {
            shape: o.shape.parry_shape().0,
            pose: o.shape.parry_pose(o.position(), o.orientation()),
            name: format!("object {i} ({})", o.name),
        });
    }
    out
}

/// The boxes at the tool tip: the camera housing and the gripper's parts.
pub fn tool_boxes(camera: &CameraConfig) -> Vec<ToolBox> {
    let mut out = vec![ToolBox {
        name: "camera".into(),
        centre_m: Vec3::new(0.0, camera.mount_up_m, -camera.mount_back_m),
        size_m: Vec3::from(camera.housing_m),
    }];
    out.extend(camera.gripper.parts.iter().map(|p| ToolBox {
        name: p.name.clone(),
        centre_m: Vec3::from(p.centre_m),
        size_m: Vec3::from(p.size_m),
    }));
    out
}

impl ArmInScene {
    /// The default UR5 in a scene.
    pub fn new(scene: &Scene, camera: &CameraConfig, motion: MotionConfig) -> Self {
        Self {
            model: ArmCollisionModel::new(
                Ur5::default(),
                scene_obstacles(scene),
                &tool_boxes(camera),
            ),
            motion,
        }
    }

    /// The collision model.
    pub fn model(&self) -> &ArmCollisionModel {
        &self.model
    }

    /// The arm's links in a configuration, for the renderer to draw and mask.
    pub fn robot_capsules(&self, q: &Joints) -> Vec<RobotCapsule> {
        let f = |v: glam::DVec3| Vec3::new(v.x as f32, v.y as f32, v.z as f32);
        link_capsules(self.model.arm(), q)
            .into_iter()
            .map(|(a, b, r)| RobotCapsule {
                a_m: f(a),
                b_m: f(b),
                radius_m: r as f32,
            })
            .collect()
    }

    /// Moves through `views` in order from home: the joints at each view (None where it was not reached; the arm
    /// then stays where it was).
    pub fn move_through(
        &self,
        views: &[ToolTipPose],
        seed: u64,
    ) -> Result<Vec<(MoveOutcome, Joints)>, EnvError> {
        let mut joints = HOME_JOINTS;
        let mut out = Vec::with_capacity(views.len());
        for (i, view) in views.iter().enumerate() {
            let outcome = self.move_to(&joints, view, seed.wrapping_add(i as u64))?;
            if let MoveOutcome::Reached { joints: q, .. } = &outcome {
                joints = *q;
            }
            out.push((outcome, joints));
        }
        Ok(out)
    }

    /// The joint solution nearest to `current` for a pose, if the pose is reachable.
    pub fn solve(&self, pose: &ToolTipPose, current: &Joints) -> Result<Option<Joints>, EnvError> {
        Ok(self
            .model
            .arm()
            .inverse_nearest(&world_from_tip(pose)?, current))
    }

    /// Whether a pose is a viewpoint: reachable, and collision-free at the solution nearest to `current`.
    pub fn is_viewpoint(&self, pose: &ToolTipPose, current: &Joints) -> Result<bool, EnvError> {
        Ok(self
            .solve(pose, current)?
            .is_some_and(|q| self.model.check(&q).is_none()))
    }

    /// Moves from `current` to a pose: inverse kinematics, a goal check, then a straight or planned path.
    pub fn move_to(
        &self,
        current: &Joints,
        pose: &ToolTipPose,
        seed: u64,
    ) -> Result<MoveOutcome, EnvError> {
        let Some(goal) = self.solve(pose, current)? else {
            return Ok(MoveOutcome::Unreachable(format!(
                "no joint solution within the limits for {pose:?}"
            )));
        };
        if let Some(hit) = self.model.check(&goal) {
            return Ok(MoveOutcome::Collision(hit));
        }
        match plan_motion(&self.model, current, &goal, &self.motion, seed) {
            Ok(path) => Ok(MoveOutcome::Reached {
                joints: goal,
                path_length_rad: path.length_rad,
                waypoints: path.waypoints.len(),
            }),
            Err(ArmError::NoPath(why)) => Ok(MoveOutcome::Collision(why)),
            Err(e) => Err(e.into()),
        }
    }
}
