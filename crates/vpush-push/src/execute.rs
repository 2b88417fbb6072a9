//! Executing a push in physics: a kinematic box standing in for the gripper's closed fingers approaches behind
//! the start just above the board, pushes the given length along the direction (or until it stalls at its
//! stand-in for a force limit), retreats, and the objects settle. What it did is measured per object:
//! displacement of the centre, drops, and the deepest interpenetration left behind (a physics sanity check).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use vpush_core::setting::{check, check_each, check_positive};

use vpush_env::{EnvError, ViewEnv};
use vpush_sim::{dropped_objects, ObjectShape, PhysicsConfig, Scene, SceneObject, SceneWorld};

use crate::PushError;

/// The pusher and how it moves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushConfig {
    /// Full size of the pusher box: along the push, across it, and up, metres (the closed 2F-85 fingers).
    pub pusher_size_m: [f32; 3],
    /// Gap between the board and the pusher's bottom, metres.
    pub clearance_m: f32,
    /// How far behind the start the pusher's front face begins, metres.
    pub approach_m: f32,
    /// Pusher speed, metres per second.
    pub speed_mps: f32,
    /// An object whose centre moved more than this counts as moved, metres.
    pub moved_threshold_m: f32,
    /// The pusher stops advancing (and retreats) once any contact penetrates deeper than this, metres: the
    /// stand-in for the arm's force limit. A position-driven body has infinite mass, and without a limit it
    /// would drive an object jammed against a wall or a neighbour on into it (2.6 % of the 54,018 pushes of the
    /// label data stalled).
    pub stall_penetration_m: f32,
}

impl Default for PushConfig {
    fn default() -> Self {
        Self {
            pusher_size_m: [0.02, 0.05, 0.04],
            clearance_m: 0.005,
            approach_m: 0.03,
            speed_mps: 0.1,
            moved_threshold_m: 0.005,
            stall_penetration_m: 0.003,
        }
    }
}

impl PushConfig {
    /// Most physics steps the pusher's drive (forward and back) may take.
    pub const MAX_DRIVE_STEPS: f32 = 200_000.0;

    /// Checks every value: a pusher of gripper size (a huge box sends the collision library out of its
    /// depth), a speed at which a push ends.
    pub fn validate(&self) -> Result<(), PushError> {
        for (i, v) in self.pusher_size_m.iter().enumerate() {
            check_positive(&format!("push.pipeline.push.pusher_size_m[{i}]"), *v, 0.5)?;
        }
        check("push.pipeline.push.clearance_m", self.clearance_m, 0.0, 0.2)?;
        check("push.pipeline.push.approach_m", self.approach_m, 0.0, 0.5)?;
        check("push.pipeline.push.speed_mps", self.speed_mps, 1e-3, 5.0)?;
        check_positive(
            "push.pipeline.push.moved_threshold_m",
            self.moved_threshold_m,
            1.0,
        )?;
        check_positive(
            "push.pipeline.push.stall_penetration_m",
            self.stall_penetration_m,
            0.1,
        )?;
        Ok(())
    }
}

/// A push to execute.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushCommand {
    /// Where the pusher's front face first touches the object, world (x, y), metres.
    pub start_m: [f32; 2],
    /// Direction in the world xy plane, radians from +x.
    pub direction_rad: f32,
    /// Length past the start, metres.
    pub length_m: f32,
}

/// What a push did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushOutcome {
    /// Euclidean distance each object's centre moved, metres.
    pub displacement_m: Vec<f32>,
    /// Sum of the displacements, metres.
    pub total_displacement_m: f32,
    /// Objects that moved more than the threshold.
    pub moved: Vec<usize>,
    /// Objects that dropped (tilted past the limit or left the board) in this push.
    pub dropped: Vec<usize>,
    /// The pusher's start pose overlapped an object: nothing was executed.
    pub blocked: bool,
    /// The pusher stopped short of the full length because a contact penetrated past the stall limit.
    pub stalled: bool,
    /// Deepest interpenetration of two objects after the push, metres (0 when none touch).
    pub deepest_overlap_m: f32,
    /// Lowest point of any object below the board top after the push, metres (0 when none is below).
    pub below_board_m: f32,
    /// Simulation steps.
    pub steps: usize,
}

/// Executes a push on a copy of the scene: returns the scene after the push, settled, and what happened.
pub fn execute_push(
    scene: &Scene,
    command: &PushCommand,
    push: &PushConfig,
    physics: &PhysicsConfig,
) -> Result<(Scene, PushOutcome), PushError> {
    check_command(command, push, physics)?;
    let d = Vec3::new(
        command.direction_rad.cos(),
        command.direction_rad.sin(),
        0.0,
    );
    let half = 0.5 * Vec3::from(push.pusher_size_m);
    let z = scene.shelf.board_top_z_m + push.clearance_m + half.z;
    let start = Vec3::new(command.start_m[0], command.start_m[1], z);
    // The pusher's centre sits half its thickness behind its front face.
    let from = start - d * (push.approach_m + half.x);
    let to = start + d * (command.length_m - half.x);
    let before: Vec<Vec3> = scene.objects.iter().map(|o| o.position()).collect();
    let dropped_before = dropped_objects(scene, physics);

    let mut world = SceneWorld::new(scene, physics)?;
    // Blocked when the pusher would start inside an object: the gripper cannot stand there.
    let mut probe = scene.clone();
    probe.objects.push(SceneObject {
        name: "pusher".into(),
        shape: ObjectShape::Box {
            size_m: push.pusher_size_m,
        },
        mass_kg: 1.0,
        position_m: from.to_array(),
        orientation_xyzw: glam::Quat::from_rotation_z(command.direction_rad).to_array(),
    });
    let pusher_index = probe.objects.len() - 1;
    if let Some((i, j, depth)) = probe.deepest_overlap()? {
        if depth > 0.0 && (i == pusher_index || j == pusher_index) {
            return Ok((scene.clone(), PushOutcome::nothing(scene, true)));
        }
    }
    let pusher = world.add_kinematic_box(half, from, command.direction_rad);
    let dt = physics.timestep_s;
    let step_m = push.speed_mps * dt;
    let mut steps = 0usize;
    // Drives the pusher from a to b; with a limit, it stops at the first step whose deepest contact exceeds it.
    // Returns where the pusher got and whether it stopped short.
    let mut drive = |world: &mut SceneWorld, a: Vec3, b: Vec3, limit: Option<f32>| {
        let n = ((b - a).length() / step_m).ceil().max(1.0) as usize;
        let mut at = a;
        for k in 1..=n {
            at = a.lerp(b, k as f32 / n as f32);
            world.move_kinematic(pusher, at);
            world.step();
            steps += 1;
            if limit.is_some_and(|l| world.deepest_contact_m() > l) {
                return (at, true);
            }
        }
        (at, false)
    };
    // Forward until the full length or a stall, then back to where it started.
    let (reached, stalled) = drive(&mut world, from, to, Some(push.stall_penetration_m));
    drive(&mut world, reached, from, None);
    world.remove_body(pusher);
    let (settle_steps, _) = world.settle();
    steps += settle_steps;
    let mut after = scene.clone();
    world.write_poses(&mut after);
    let outcome = outcome_of(
        scene,
        &after,
        &before,
        &dropped_before,
        (push, physics),
        (stalled, steps),
    )?;
    Ok((after, outcome))
}

/// Refuses a push whose numbers are out of range, or whose drive would take more physics steps than allowed
/// (one per `speed * timestep` of travel), before anything is simulated.
fn check_command(
    command: &PushCommand,
    push: &PushConfig,
    physics: &PhysicsConfig,
) -> Result<(), PushError> {
    push.validate()?;
    check_each("push start_m", &command.start_m, -10.0, 10.0)?;
    check("push direction_rad", command.direction_rad, -100.0, 100.0)?;
    check("push length_m", command.length_m, 0.0, 1.0)?;
    // The drive below takes one physics step per speed * timestep of travel: bound it before it starts.
    let travel_m = 2.0 * (push.approach_m + command.length_m + push.pusher_size_m[0]);
    let drive_steps = travel_m / (push.speed_mps * physics.timestep_s);
    if drive_steps > PushConfig::MAX_DRIVE_STEPS {
        return Err(PushError::Setting(vpush_core::SettingError::new("push.pipeline.push.speed_mps", format!(
            "a push of {} m at {} m/s with {} s steps takes {drive_steps:.0} physics steps, more than {}",
            command.length_m,
            push.speed_mps,
            physics.timestep_s,
            PushConfig::MAX_DRIVE_STEPS
        ))));
    }
    Ok(())
}

/// What the push did: displacements, drops it caused, and the physics sanity of the scene after it.
fn outcome_of(
    scene: &Scene,
    after: &Scene,
    before: &[Vec3],
    dropped_before: &[usize],
    (push, physics): (&PushConfig, &PhysicsConfig),
    (stalled, steps): (bool, usize),
) -> Result<PushOutcome, PushError> {
    let displacement_m: Vec<f32> = after
        .objects
        .iter()
        .zip(before)
        .map(|(o, b)| o.position().distance(*b))
        .collect();
    let dropped = dropped_objects(after, physics)
        .into_iter()
        .filter(|i| !dropped_before.contains(i))
        .collect();
    let below_board_m = after
        .objects
        .iter()
        .map(|o| scene.shelf.board_top_z_m - o.shape.world_aabb(o.position(), o.orientation()).0.z)
        .fold(0.0f32, f32::max);
    let outcome = PushOutcome {
        total_displacement_m: displacement_m.iter().sum(),
        moved: (0..displacement_m.len())
            .filter(|&i| displacement_m[i] > push.moved_threshold_m)
            .collect(),
        displacement_m,
        dropped,
        blocked: false,
        stalled,
        deepest_overlap_m: after.deepest_overlap()?.map_or(0.0, |(_, _, d)| d.max(0.0)),
        below_board_m,
        steps,
    };
    Ok(outcome)
}

impl PushOutcome {
    fn nothing(scene: &Scene, blocked: bool) -> Self {
        Self {
            displacement_m: vec![0.0; scene.objects.len()],
            total_displacement_m: 0.0,
            moved: Vec::new(),
            dropped: Vec::new(),
            blocked,
            stalled: false,
            deepest_overlap_m: 0.0,
            below_board_m: 0.0,
            steps: 0,
        }
    }
}

/// Executes a push in physics on the environment's current scene. Unless the push was blocked, the
/// environment goes on in the pushed scene (renderer and arm obstacles anew, the map kept as it is).
pub fn push_in_env(
    env: &mut ViewEnv,
    command: &PushCommand,
    push: &PushConfig,
) -> Result<PushOutcome, PushError> {
    let scene = env.scene().ok_or(EnvError::State("push before reset"))?;
    let (after, outcome) = execute_push(scene, command, push, env.setup().physics())?;
    if !outcome.blocked {
        env.replace_scene(after)?;
    }
    Ok(outcome)
}
