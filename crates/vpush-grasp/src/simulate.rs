//! A grasp in physics: the two finger pads of the gripper as kinematic bodies in rapier, among the scene's
//! dynamic objects. They come in along the approach, open; close until each presses `squeeze_m` into the target
//! (the stand-in for the gripper's force limit, as a push's penetration stall is for the arm's) or meets the
//! other; lift; hold. The grasp succeeds when the target rose by `success_rise_m` and stayed upright.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use vpush_core::setting::check;
use vpush_sim::{KinematicBody, KinematicPart, KinematicShape, PhysicsConfig, Scene, SceneWorld};

use crate::{GraspError, GraspPlan};

/// How a grasp is simulated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraspSimConfig {
    /// A finger pad's size: along the approach, across (its thickness), and tall; metres (the 2F-85's pads).
    pub pad_size_m: [f32; 3],
    /// The approach's speed, metres per second.
    pub approach_speed_mps: f32,
    /// Each finger's closing speed, metres per second.
    pub close_speed_mps: f32,
    /// A finger stops when it presses this deep into the target: the force limit's stand-in, metres.
    pub squeeze_m: f32,
    /// The lift's speed, metres per second.
    pub lift_speed_mps: f32,
    /// How long the lifted object is held, seconds.
    pub hold_s: f32,
    /// The target must rise at least this much, metres.
    pub success_rise_m: f32,
    /// ... and tilt no more than this, degrees.
    pub upright_tilt_deg: f32,
}

impl Default for GraspSimConfig {
    fn default() -> Self {
        Self {
            pad_size_m: [0.022, 0.008, 0.037],
            approach_speed_mps: 0.1,
            close_speed_mps: 0.05,
            squeeze_m: 0.002,
            lift_speed_mps: 0.05,
            hold_s: 1.0,
            success_rise_m: 0.04,
            upright_tilt_deg: 20.0,
        }
    }
}

impl GraspSimConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), GraspError> {
        for (i, v) in self.pad_size_m.iter().enumerate() {
            check(
                [
                    "grasp.sim.pad_size_m[0]",
                    "grasp.sim.pad_size_m[1]",
                    "grasp.sim.pad_size_m[2]",
                ][i],
                *v,
                0.001,
                0.2,
            )?;
        }
        check(
            "grasp.sim.approach_speed_mps",
            self.approach_speed_mps,
            0.001,
            2.0,
        )?;
        check(
            "grasp.sim.close_speed_mps",
            self.close_speed_mps,
            0.001,
            2.0,
        )?;
        check("grasp.sim.squeeze_m", self.squeeze_m, 0.0, 0.01)?;
        check("grasp.sim.lift_speed_mps", self.lift_speed_mps, 0.001, 2.0)?;
        check("grasp.sim.hold_s", self.hold_s, 0.0, 10.0)?;
        check("grasp.sim.success_rise_m", self.success_rise_m, 0.0, 0.5)?;
        check(
            "grasp.sim.upright_tilt_deg",
            self.upright_tilt_deg,
            0.0,
            90.0,
        )?;
        Ok(())
    }
}

/// What the simulated grasp did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspOutcome {
    /// The target rose by `success_rise_m` and stayed upright.
    pub success: bool,
    /// How far the target rose, metres.
    pub rise_m: f32,
    /// Its tilt at the end, degrees.
    pub tilt_deg: f32,
    /// Whether each finger pressed on the target when it stopped.
    pub touched: [bool; 2],
    /// The gap between the pads when they stopped, metres.
    pub closed_gap_m: f32,
    /// The deepest a pad sank into the target while holding it, metres (the solver's slack; a pad never
    /// passes through).
    pub deepest_pad_m: f32,
    /// Every other object's displacement in the board plane, metres.
    pub others_displacement_m: Vec<f32>,
}

/// The two pads: placed along the approach `back_m` behind the grasp point, `half_gap_m` either side of it,
/// `up_m` above it.
struct Pads {
    point: Vec3,
    approach: Vec3,
    across: Vec3,
    rotation: Quat,
    thickness: f32,
}

impl Pads {
    fn pose(&self, side: f32, half_gap_m: f32, back_m: f32, up_m: f32) -> (Vec3, Quat) {
        let centre = self.point - self.approach * back_m
            + self.across * side * (half_gap_m + 0.5 * self.thickness)
            + Vec3::Z * up_m;
        (centre, self.rotation)
    }
}

fn steps(distance_m: f32, speed_mps: f32, dt: f32) -> usize {
    (distance_m / (speed_mps * dt)).ceil().max(1.0) as usize
}

/// Simulates `plan` on object `target` of a settled `scene`.
pub fn simulate_grasp(
    scene: &Scene,
    target: usize,
    plan: &GraspPlan,
    grasp: &crate::GraspConfig,
    physics: &PhysicsConfig,
) -> Result<GraspOutcome, GraspError> {
    let config = &grasp.sim;
    let mut world = SceneWorld::new(scene, physics)?;
    let dt = physics.timestep_s;
    let theta = plan.yaw_deg.to_radians();
    let pads = Pads {
        point: Vec3::from(plan.point_m),
        approach: Vec3::new(-theta.sin(), theta.cos(), 0.0),
        across: Vec3::new(theta.cos(), theta.sin(), 0.0),
        rotation: Quat::from_rotation_z(theta),
        thickness: config.pad_size_m[1],
    };
    let half = Vec3::new(
        config.pad_size_m[1],
        config.pad_size_m[0],
        config.pad_size_m[2],
    ) * 0.5;
    let part = [KinematicPart {
        shape: KinematicShape::Cuboid {
            half_extents_m: half,
        },
        body_from_part: (Vec3::ZERO, Quat::IDENTITY),
    }];
    let open = 0.5 * grasp.max_opening_m;
    let sides = [-1.0f32, 1.0];
    let fingers: Vec<KinematicBody> = sides
        .iter()
        .map(|s| world.add_kinematic(&part, pads.pose(*s, open, grasp.pre_grasp_m, 0.0)))
        .collect();
    let start = world.object_pose(target).map(|p| p.0).unwrap_or(Vec3::ZERO);
    let before: Vec<Vec3> = (0..scene.objects.len())
        .map(|i| world.object_pose(i).map_or(Vec3::ZERO, |p| p.0))
        .collect();
    let drive = |world: &mut SceneWorld, gaps: [f32; 2], back: f32, up: f32| {
        for (k, finger) in fingers.iter().enumerate() {
            world.move_kinematic(*finger, pads.pose(sides[k], gaps[k], back, up));
        }
        world.step();
    };
    // In, open.
    let n = steps(grasp.pre_grasp_m, config.approach_speed_mps, dt);
    for i in 1..=n {
        drive(
            &mut world,
            [open; 2],
            grasp.pre_grasp_m * (1.0 - i as f32 / n as f32),
            0.0,
        );
    }
    // Close, each finger until it presses in or meets the middle.
    let mut gaps = [open; 2];
    let mut stopped = [false; 2];
    for _ in 0..steps(open, config.close_speed_mps, dt) {
        for k in 0..2 {
            if !stopped[k] {
                gaps[k] = (gaps[k] - config.close_speed_mps * dt).max(0.0);
                stopped[k] = gaps[k] == 0.0;
            }
        }
        drive(&mut world, gaps, 0.0, 0.0);
        for (k, finger) in fingers.iter().enumerate() {
            stopped[k] |= world.contact_depth_m(*finger, target) >= config.squeeze_m;
        }
        if stopped.iter().all(|s| *s) {
            break;
        }
    }
    let touched = [0, 1].map(|k| world.contact_depth_m(fingers[k], target) > 0.0);
    // Lift, then hold.
    let n = steps(grasp.lift_m, config.lift_speed_mps, dt);
    let mut deepest = 0.0f32;
    for i in 1..=n {
        drive(&mut world, gaps, 0.0, grasp.lift_m * i as f32 / n as f32);
    }
    for _ in 0..(config.hold_s / dt).ceil() as usize {
        drive(&mut world, gaps, 0.0, grasp.lift_m);
        for finger in &fingers {
            deepest = deepest.max(world.contact_depth_m(*finger, target));
        }
    }
    let (end, rotation) = world.object_pose(target).unwrap_or((start, Quat::IDENTITY));
    let tilt_deg = (rotation * Vec3::Z)
        .dot(Vec3::Z)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    let rise_m = end.z - start.z;
    let others_displacement_m = (0..scene.objects.len())
        .filter(|i| *i != target)
        .map(|i| {
            let now = world.object_pose(i).map_or(before[i], |p| p.0);
            (now - before[i]).truncate().length()
        })
        .collect();
    Ok(GraspOutcome {
        success: rise_m >= config.success_rise_m && tilt_deg <= config.upright_tilt_deg,
        rise_m,
        tilt_deg,
        touched,
        closed_gap_m: gaps[0] + gaps[1],
        deepest_pad_m: deepest,
        others_displacement_m,
    })
}
