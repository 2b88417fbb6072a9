//! A grasp in physics: the gripper's palm as a kinematic body in rapier, its two finger pads dynamic bodies on
//! prismatic joints of it, each driven closed by a motor whose force is capped at `grip_force_n` (as the
//! 2F-85's is), among the scene's dynamic objects. The palm comes in along the approach with the fingers open;
//! the fingers close until they meet the target or each other; the palm lifts and holds, the motors still
//! squeezing. What keeps the target up is friction on the pads, at most `friction x grip force` each, so a weak
//! grip or a heavy object slips. The grasp succeeds when the target rose by `success_rise_m` and stayed
//! upright.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use vpush_core::setting::check;
use vpush_sim::{FingerMount, KinematicPart, KinematicShape, PhysicsConfig, Scene, SceneWorld};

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
    /// The largest force each finger's motor closes with, newtons (the 2F-85: 20 to 235 N).
    pub grip_force_n: f32,
    /// Each finger's mass, kilograms.
    pub finger_mass_kg: f32,
    /// How long the fingers keep closing after they would have met, seconds (to come to rest on the target).
    pub close_settle_s: f32,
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
            grip_force_n: 20.0,
            finger_mass_kg: 1.0,
            close_settle_s: 0.3,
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
        check("grasp.sim.grip_force_n", self.grip_force_n, 0.0, 1000.0)?;
        check("grasp.sim.finger_mass_kg", self.finger_mass_kg, 0.001, 5.0)?;
        check("grasp.sim.close_settle_s", self.close_settle_s, 0.0, 5.0)?;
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
    /// Whether each finger pressed on the target when the fingers had closed.
    pub touched: [bool; 2],
    /// The gap between the pads when they had closed, metres.
    pub closed_gap_m: f32,
    /// The deepest a pad sank into the target while holding it, metres (the solver's slack; a pad never
    /// passes through).
    pub deepest_pad_m: f32,
    /// Every other object's displacement in the board plane, metres.
    pub others_displacement_m: Vec<f32>,
}

/// Where the palm is: `back_m` behind the grasp point along the approach, `up_m` above it, turned to the
/// approach (its x across the fingers, its y along the approach).
struct Palm {
    point: Vec3,
    approach: Vec3,
    rotation: Quat,
}

impl Palm {
    fn pose(&self, back_m: f32, up_m: f32) -> (Vec3, Quat) {
        (
            self.point - self.approach * back_m + Vec3::Z * up_m,
            self.rotation,
        )
    }
}

fn steps(distance_m: f32, speed_mps: f32, dt: f32) -> usize {
    (distance_m / (speed_mps * dt)).ceil().max(1.0) as usize
}

/// The two fingers' mounts on the palm: each open at half the gripper's opening either side of the grasp
/// point, closing towards it.
fn finger_mounts(config: &GraspSimConfig, open_m: f32) -> [FingerMount; 2] {
    let [length, thickness, height] = config.pad_size_m;
    [-1.0f32, 1.0].map(|side| FingerMount {
        pad: KinematicPart {
            shape: KinematicShape::Cuboid {
                half_extents_m: Vec3::new(thickness, length, height) * 0.5,
            },
            body_from_part: (Vec3::ZERO, Quat::IDENTITY),
        },
        palm_from_finger_m: Vec3::X * side * (open_m + 0.5 * thickness),
        closing_axis: Vec3::X * -side,
        travel_m: open_m,
        mass_kg: config.finger_mass_kg,
        max_force_n: config.grip_force_n,
    })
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
    let palm = Palm {
        point: Vec3::from(plan.point_m),
        approach: Vec3::new(-theta.sin(), theta.cos(), 0.0),
        rotation: Quat::from_rotation_z(theta),
    };
    let open = 0.5 * grasp.max_opening_m;
    let hand = world.add_kinematic(&[], palm.pose(grasp.pre_grasp_m, 0.0));
    let mounts = finger_mounts(config, open);
    let fingers = mounts.map(|m| world.add_force_finger(hand, &m));
    let start = world.object_pose(target).map(|p| p.0).unwrap_or(Vec3::ZERO);
    let before: Vec<Vec3> = (0..scene.objects.len())
        .map(|i| world.object_pose(i).map_or(Vec3::ZERO, |p| p.0))
        .collect();
    let drive = |world: &mut SceneWorld, back: f32, up: f32| {
        world.move_kinematic(hand, palm.pose(back, up));
        world.step();
    };
    // In, open (the motors hold the fingers where they are, with at most the grip force).
    let n = steps(grasp.pre_grasp_m, config.approach_speed_mps, dt);
    for i in 1..=n {
        drive(
            &mut world,
            grasp.pre_grasp_m * (1.0 - i as f32 / n as f32),
            0.0,
        );
    }
    // Close until they meet the target or each other, and come to rest there.
    for finger in fingers {
        world.drive_finger(finger, config.close_speed_mps);
    }
    let close =
        steps(open, config.close_speed_mps, dt) + (config.close_settle_s / dt).ceil() as usize;
    for _ in 0..close {
        drive(&mut world, 0.0, 0.0);
    }
    let touched = fingers.map(|f| world.finger_contact_depth_m(f, target) > 0.0);
    let travel = [0, 1].map(|k| world.finger_travel_m(fingers[k], &mounts[k]));
    // Lift, then hold, still squeezing.
    let n = steps(grasp.lift_m, config.lift_speed_mps, dt);
    let mut deepest = 0.0f32;
    for i in 1..=n {
        drive(&mut world, 0.0, grasp.lift_m * i as f32 / n as f32);
    }
    for _ in 0..(config.hold_s / dt).ceil() as usize {
        drive(&mut world, 0.0, grasp.lift_m);
        for finger in fingers {
            deepest = deepest.max(world.finger_contact_depth_m(finger, target));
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
        closed_gap_m: (2.0 * open - travel[0] - travel[1]).max(0.0),
        deepest_pad_m: deepest,
        others_displacement_m,
    })
}
