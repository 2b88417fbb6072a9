//! What pushes in physics, and how it moves.
//!
//! The real robot pushes with the whole Robotiq gripper on the UR5: two closed fingers in front, the gripper
//! body behind them, the camera housing 6 cm above the tool tip and the wrist links behind that, all pitched
//! 10 degrees down. A lone finger box whose lowest point is a few millimetres above the board cannot tip an
//! upright object (the lowest contact would have to be several centimetres up), so a simulation with the
//! finger alone never drops anything. [`Pusher`] puts the robot's parts into the physics world as kinematic
//! bodies that follow the tool tip along the push line; the arm's joints come from inverse kinematics at every
//! step, starting from the arm's configuration. The lone finger stays available ([`PusherBody::Finger`]), to
//! compare.
//!
//! The tool tip moves in straight lines with a trapezoidal speed profile, as a UR5's linear move does: in
//! along the push line from a lead-in behind the approach pose, through the push, and back out.

use glam::{DAffine3, DVec3, Quat, Vec3};
use serde::{Deserialize, Serialize};

use vpush_arm::{link_capsules, ArmCollisionModel, Joints, ToolBox, Ur5};
use vpush_env::{scene_obstacles, tool_boxes, world_from_tip};
use vpush_sim::{
    CameraConfig, KinematicBody, KinematicPart, KinematicShape, ObjectShape, Scene, SceneObject,
    SceneWorld, ToolTipPose,
};

use crate::{PushArmConfig, PushCommand, PushConfig, PushError};

/// Which robot parts push.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PusherBody {
    /// The fingers, the gripper body, the camera housing and the arm's links, posed by inverse kinematics.
    #[default]
    Gripper,
    /// A lone box of the closed fingers' size just above the board (`pusher_size_m`, `clearance_m`).
    Finger,
}

/// The robot's parts as kinematic bodies, valid once built: the arm, the parts at its tool tip, how it holds
/// the gripper, and how it moves.
pub struct Pusher {
    push: PushConfig,
    rig: Rig,
}

enum Rig {
    Finger,
    Gripper(Box<GripperRig>),
}

struct GripperRig {
    arm: Ur5,
    hold: PushArmConfig,
    tool_boxes: Vec<ToolBox>,
    tool_parts: Vec<KinematicPart>,
}

/// The first link the physics carries: the base stands on the table below the board, the others can reach
/// into the shelf.
const FIRST_SIMULATED_LINK: usize = 1;

impl Pusher {
    /// The pusher `push.body` names: the whole gripper held as `hold` says, with the camera's housing and
    /// gripper parts, or the lone finger.
    pub fn new(
        push: &PushConfig,
        hold: &PushArmConfig,
        camera: &CameraConfig,
    ) -> Result<Self, PushError> {
        push.validate()?;
        let rig = match push.body {
            PusherBody::Finger => Rig::Finger,
            PusherBody::Gripper => {
                let tool_boxes = tool_boxes(camera);
                let tool_parts = tool_boxes
                    .iter()
                    .map(|b| KinematicPart {
                        shape: KinematicShape::Cuboid {
                            half_extents_m: 0.5 * b.size_m,
                        },
                        body_from_part: (b.centre_m, Quat::IDENTITY),
                    })
                    .collect();
                Rig::Gripper(Box::new(GripperRig {
                    arm: Ur5::default(),
                    hold: hold.clone(),
                    tool_boxes,
                    tool_parts,
                }))
            }
        };
        Ok(Self {
            push: push.clone(),
            rig,
        })
    }

    /// The lone finger of `push` (whatever `push.body` says).
    pub fn finger(push: &PushConfig) -> Result<Self, PushError> {
        push.validate()?;
        Ok(Self {
            push: push.clone(),
            rig: Rig::Finger,
        })
    }

    /// How it moves.
    pub fn config(&self) -> &PushConfig {
        &self.push
    }

    /// Which parts push.
    pub fn body(&self) -> PusherBody {
        match self.rig {
            Rig::Finger => PusherBody::Finger,
            Rig::Gripper(_) => PusherBody::Gripper,
        }
    }

    /// Where the push line starts, metres along the push from `command.start_m` (negative: behind it).
    pub(crate) fn line_start_m(&self) -> f32 {
        -(self.push.approach_m + self.push.lead_in_m)
    }

    /// Places the robot at `along_m` on the push line before the push: `None` when it cannot stand there (out
    /// of reach, or a part overlaps an object or the shelf), else its bodies in `world`.
    pub(crate) fn place(
        &self,
        world: &mut SceneWorld,
        scene: &Scene,
        command: &PushCommand,
        from_joints: &Joints,
    ) -> Result<Option<PlacedPusher>, PushError> {
        let along_m = self.line_start_m();
        match &self.rig {
            Rig::Finger => {
                let pose = self.finger_pose(scene, command, along_m);
                if finger_overlaps(scene, &self.push, pose)? {
                    return Ok(None);
                }
                let part = KinematicPart {
                    shape: KinematicShape::Cuboid {
                        half_extents_m: 0.5 * Vec3::from(self.push.pusher_size_m),
                    },
                    body_from_part: (Vec3::ZERO, Quat::IDENTITY),
                };
                let mut placed = PlacedPusher::default();
                placed.add(world, vec![part], pose);
                Ok(Some(placed))
            }
            Rig::Gripper(rig) => {
                let tip = world_from_tip(&rig.tool_pose(scene, command, along_m))?;
                let Some(q) = rig.arm.inverse_nearest(&tip, from_joints) else {
                    return Ok(None);
                };
                let model = ArmCollisionModel::new(
                    rig.arm.clone(),
                    scene_obstacles(scene),
                    &rig.tool_boxes,
                );
                if model.check(&q).is_some() {
                    return Ok(None);
                }
                let mut placed = PlacedPusher {
                    joints: Some(q),
                    ..PlacedPusher::default()
                };
                placed.add(world, rig.tool_parts.clone(), affine_pose(&tip));
                for (a, b, radius_m) in rig.link_segments(&q) {
                    let (pose, part) = link_body(a, b, radius_m);
                    placed.add(world, vec![part], pose);
                }
                Ok(Some(placed))
            }
        }
    }

    /// Drives the placed robot to `along_m` on the push line over the next step. False when the arm cannot
    /// reach it (the robot then stays where it was).
    pub(crate) fn move_to(
        &self,
        world: &mut SceneWorld,
        placed: &mut PlacedPusher,
        scene: &Scene,
        command: &PushCommand,
        along_m: f32,
    ) -> Result<bool, PushError> {
        match (&self.rig, placed.joints.as_mut()) {
            (Rig::Gripper(rig), Some(joints)) => {
                let tip = world_from_tip(&rig.tool_pose(scene, command, along_m))?;
                let Some(q) = rig.arm.inverse_nearest(&tip, joints) else {
                    return Ok(false);
                };
                *joints = q;
                placed.poses[0] = affine_pose(&tip);
                for (pose, (a, b, radius_m)) in
                    placed.poses[1..].iter_mut().zip(rig.link_segments(&q))
                {
                    *pose = link_body(a, b, radius_m).0;
                }
            }
            _ => placed.poses[0] = self.finger_pose(scene, command, along_m),
        }
        for (body, pose) in placed.bodies.iter().zip(&placed.poses) {
            world.move_kinematic(*body, *pose);
        }
        Ok(true)
    }

    /// The finger box's centre and turn with its front face at `along_m` on the push line.
    fn finger_pose(&self, scene: &Scene, command: &PushCommand, along_m: f32) -> (Vec3, Quat) {
        let half = 0.5 * Vec3::from(self.push.pusher_size_m);
        let d = Vec3::new(
            command.direction_rad.cos(),
            command.direction_rad.sin(),
            0.0,
        );
        let z = scene.shelf.board_top_z_m + self.push.clearance_m + half.z;
        let front = Vec3::new(command.start_m[0], command.start_m[1], z) + d * along_m;
        (
            front - d * half.x,
            Quat::from_rotation_z(command.direction_rad),
        )
    }
}

impl GripperRig {
    /// The tool-tip pose with the tip at `along_m` on the push line, held as configured.
    fn tool_pose(&self, scene: &Scene, command: &PushCommand, along_m: f32) -> ToolTipPose {
        tool_pose_along(command, along_m, &self.hold, scene.shelf.board_top_z_m)
    }

    /// The simulated links' axis segments (world, metres) and radii in configuration `q`.
    fn link_segments(&self, q: &Joints) -> impl Iterator<Item = (Vec3, Vec3, f32)> {
        // The arm's own collision capsules: the physics pushes with what the planner checks.
        link_capsules(&self.arm, q)
            .into_iter()
            .skip(FIRST_SIMULATED_LINK)
            .map(|(a, b, radius_m)| (to_f32(a), to_f32(b), radius_m as f32))
    }
}

/// The tool-tip pose of a push with the tip at `along_m` along the push from its start, the tip
/// `hold.tip_height_m` above the board, pointing along the push and pitched down by `hold.pitch_deg`.
pub(crate) fn tool_pose_along(
    command: &PushCommand,
    along_m: f32,
    hold: &PushArmConfig,
    board_top_z_m: f32,
) -> ToolTipPose {
    let (dy, dx) = command.direction_rad.sin_cos();
    // Yaw 0 points the tool along +y; the tool's approach is (-sin yaw, cos yaw).
    ToolTipPose {
        x_m: command.start_m[0] + dx * along_m,
        y_m: command.start_m[1] + dy * along_m,
        z_m: board_top_z_m + hold.tip_height_m,
        yaw_deg: command.direction_rad.to_degrees() - 90.0,
        pitch_deg: hold.pitch_deg,
    }
}

/// The robot's bodies in a physics world (their parts and the poses they were last driven to), and the arm's
/// joints where the whole gripper pushes.
#[derive(Default)]
pub(crate) struct PlacedPusher {
    pub(crate) bodies: Vec<KinematicBody>,
    pub(crate) parts: Vec<Vec<KinematicPart>>,
    pub(crate) poses: Vec<(Vec3, Quat)>,
    joints: Option<Joints>,
}

impl PlacedPusher {
    fn add(&mut self, world: &mut SceneWorld, parts: Vec<KinematicPart>, pose: (Vec3, Quat)) {
        self.bodies.push(world.add_kinematic(&parts, pose));
        self.parts.push(parts);
        self.poses.push(pose);
    }
}

/// Whether the finger box at `pose` overlaps an object of the scene.
fn finger_overlaps(
    scene: &Scene,
    push: &PushConfig,
    pose: (Vec3, Quat),
) -> Result<bool, PushError> {
    let mut probe = scene.clone();
    probe.objects.push(SceneObject {
        name: "pusher".into(),
        shape: ObjectShape::Box {
            size_m: push.pusher_size_m,
        },
        mass_kg: 1.0,
        position_m: pose.0.to_array(),
        orientation_xyzw: pose.1.to_array(),
    });
    let pusher_index = probe.objects.len() - 1;
    Ok(probe
        .deepest_overlap()?
        .is_some_and(|(i, j, depth)| depth > 0.0 && (i == pusher_index || j == pusher_index)))
}

/// A link capsule from `a` to `b` as a kinematic body: the body sits at `a` with its z along the link.
fn link_body(a: Vec3, b: Vec3, radius_m: f32) -> ((Vec3, Quat), KinematicPart) {
    let axis = b - a;
    let half_length_m = 0.5 * axis.length();
    let rotation = Quat::from_rotation_arc(Vec3::Z, axis.normalize_or(Vec3::Z));
    let part = KinematicPart {
        shape: KinematicShape::CapsuleZ {
            half_length_m,
            radius_m,
        },
        body_from_part: (Vec3::new(0.0, 0.0, half_length_m), Quat::IDENTITY),
    };
    ((a, rotation), part)
}

/// A rigid transform as (position, orientation) in f32.
fn affine_pose(t: &DAffine3) -> (Vec3, Quat) {
    let rotation = Quat::from_mat3(&glam::Mat3::from_cols(
        to_f32(t.matrix3.x_axis),
        to_f32(t.matrix3.y_axis),
        to_f32(t.matrix3.z_axis),
    ));
    (to_f32(t.translation), rotation.normalize())
}

fn to_f32(v: DVec3) -> Vec3 {
    v.as_vec3()
}

/// The tool tip's positions along a straight move of `distance_m`, one per physics step of `dt_s`: a UR5's
/// linear move, accelerating at `accel_mps2` up to `speed_mps`, cruising, and braking to a stop at the end
/// (a triangle when the move is too short to reach the speed). The last position is exactly `distance_m`.
pub fn trapezoid_positions(
    distance_m: f32,
    speed_mps: f32,
    accel_mps2: f32,
    dt_s: f32,
) -> Vec<f32> {
    let ramp_m = speed_mps * speed_mps / accel_mps2;
    let (peak_mps, duration_s) = if distance_m >= ramp_m {
        (speed_mps, distance_m / speed_mps + speed_mps / accel_mps2)
    } else {
        let peak = (distance_m * accel_mps2).sqrt();
        (peak, 2.0 * peak / accel_mps2)
    };
    let ramp_s = peak_mps / accel_mps2;
    let steps = (duration_s / dt_s).ceil().max(1.0) as usize;
    let at = |t: f32| {
        if t < ramp_s {
            0.5 * accel_mps2 * t * t
        } else if t < duration_s - ramp_s {
            0.5 * accel_mps2 * ramp_s * ramp_s + peak_mps * (t - ramp_s)
        } else {
            let left = (duration_s - t).max(0.0);
            distance_m - 0.5 * accel_mps2 * left * left
        }
    };
    (1..=steps)
        .map(|k| {
            if k == steps {
                distance_m
            } else {
                at(k as f32 * dt_s).min(distance_m)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trapezoid_starts_and_ends_at_rest_and_never_exceeds_its_speed() {
        let dt = 1.0 / 240.0;
        for distance in [0.001f32, 0.004, 0.05, 0.3] {
            let positions = trapezoid_positions(distance, 0.1, 1.2, dt);
            assert_eq!(positions.last().copied(), Some(distance));
            let mut last = 0.0f32;
            for (k, &s) in positions.iter().enumerate() {
                let v = (s - last) / dt;
                assert!(
                    (-1e-4..=0.1 + 1e-3).contains(&v),
                    "{distance} m, step {k}: {v} m/s"
                );
                last = s;
            }
            // The first step is slow: the move starts from rest.
            assert!(
                positions[0] / dt < 0.01 || positions.len() == 1,
                "{distance}: {positions:?}"
            );
        }
        // A long move cruises: its duration is about distance / speed + speed / accel.
        let n = trapezoid_positions(0.3, 0.1, 1.2, dt).len() as f32 * dt;
        assert!((n - (3.0 + 0.1 / 1.2)).abs() < 2.0 * dt, "{n} s");
    }
}
