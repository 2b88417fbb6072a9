//! Executing a push in physics: the robot's parts (the whole gripper on the arm, or a lone finger box; see
//! [`crate::Pusher`]) come in along the push line from behind the start, push the given length along the
//! direction (or until a contact stalls them at the stand-in for a force limit), retreat, and the objects
//! settle. What it did is measured per object: displacement of the centre, drops, and the deepest
//! interpenetration left behind (a physics sanity check).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use vpush_core::setting::{check, check_each, check_positive};

use vpush_arm::{Joints, HOME_JOINTS};
use vpush_env::{EnvError, ViewEnv};
use vpush_sim::{dropped_objects, KinematicShape, PhysicsConfig, Scene, SceneWorld};

use crate::pusher::{trapezoid_positions, PlacedPusher};
use crate::{PushArmConfig, PushError, Pusher, PusherBody};

/// The pusher and how it moves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushConfig {
    /// What pushes: the whole gripper on the arm, or a lone finger box.
    pub body: PusherBody,
    /// Full size of the pusher box: along the push, across it, and up, metres (the closed 2F-85 fingers).
    pub pusher_size_m: [f32; 3],
    /// Gap between the board and the finger box's bottom, metres (the whole gripper is held at
    /// `push.pipeline.arm.tip_height_m`).
    pub clearance_m: f32,
    /// How far behind the start the pusher's front is at the approach pose the arm plans to, metres.
    pub approach_m: f32,
    /// How far behind the approach pose the simulated motion begins, metres: the last straight stretch of
    /// the arm's way in, where the gripper can brush past the neighbours of the pushed object.
    pub lead_in_m: f32,
    /// Tool speed in and through the push, metres per second.
    pub speed_mps: f32,
    /// Tool speed of the retreat, metres per second.
    pub retreat_speed_mps: f32,
    /// Tool acceleration of every straight move, m/s^2 (a UR5's linear moves default to 1.2).
    pub accel_mps2: f32,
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
            body: PusherBody::Gripper,
            pusher_size_m: [0.02, 0.05, 0.04],
            clearance_m: 0.005,
            approach_m: 0.03,
            lead_in_m: 0.05,
            speed_mps: 0.1,
            retreat_speed_mps: 0.25,
            accel_mps2: 1.2,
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
        check("push.pipeline.push.lead_in_m", self.lead_in_m, 0.0, 0.5)?;
        check("push.pipeline.push.speed_mps", self.speed_mps, 1e-3, 5.0)?;
        check(
            "push.pipeline.push.retreat_speed_mps",
            self.retreat_speed_mps,
            1e-3,
            5.0,
        )?;
        check(
            "push.pipeline.push.accel_mps2",
            self.accel_mps2,
            0.01,
            100.0,
        )?;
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
    /// Nothing was executed: the robot could not stand at the start of the push line, or the simulation of
    /// the push blew up (`unstable`).
    pub blocked: bool,
    /// The simulation threw an object out of any valid pose; the push counts as blocked.
    #[serde(default)]
    pub unstable: bool,
    /// The pusher stopped short of the full length because a contact penetrated past the stall limit.
    pub stalled: bool,
    /// Deepest interpenetration of two objects after the push, metres (0 when none touch).
    pub deepest_overlap_m: f32,
    /// Lowest point of any object below the board top after the push, metres (0 when none is below).
    pub below_board_m: f32,
    /// Simulation steps.
    pub steps: usize,
}

/// Executes a push on a copy of the scene with `pusher`, the arm starting from the configuration nearest
/// `from_joints` (the whole gripper; the finger ignores it): returns the scene after the push, settled, and
/// what happened.
pub fn execute_push(
    scene: &Scene,
    command: &PushCommand,
    pusher: &Pusher,
    physics: &PhysicsConfig,
    from_joints: &Joints,
) -> Result<(Scene, PushOutcome), PushError> {
    simulate_push(scene, command, pusher, physics, from_joints, None)
}

/// [`execute_push`], recording the robot's motion: what another simulator needs to replay the same push.
pub fn execute_push_traced(
    scene: &Scene,
    command: &PushCommand,
    pusher: &Pusher,
    physics: &PhysicsConfig,
    from_joints: &Joints,
) -> Result<(Scene, PushOutcome, PushTrace), PushError> {
    let mut trace = PushTrace {
        timestep_s: physics.timestep_s,
        ..PushTrace::default()
    };
    let (after, outcome) = simulate_push(
        scene,
        command,
        pusher,
        physics,
        from_joints,
        Some(&mut trace),
    )?;
    Ok((after, outcome, trace))
}

/// The robot's motion during a simulated push: every kinematic body's parts, and the pose it was driven to at
/// every physics step of the way in and out (the objects then settle without it).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PushTrace {
    /// Physics step, seconds.
    pub timestep_s: f32,
    /// The parts of each body, in the body's frame.
    pub bodies: Vec<Vec<TracedPart>>,
    /// Per step, per body: world position and orientation, `[x, y, z, qx, qy, qz, qw]`.
    pub steps: Vec<Vec<[f32; 7]>>,
}

/// A part of a traced body.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TracedPart {
    /// `box` (half extents) or `capsule_z` (radius and half length of its axis along the part's z).
    pub shape: &'static str,
    /// Half side lengths of a box; `[radius, radius, half_length]` of a capsule; metres.
    pub half_extents_m: [f32; 3],
    /// Position in the body's frame, metres.
    pub position_m: [f32; 3],
    /// Orientation in the body's frame.
    pub orientation_xyzw: [f32; 4],
}

impl PushTrace {
    fn start(&mut self, placed: &PlacedPusher) {
        self.bodies = placed
            .parts
            .iter()
            .map(|parts| {
                parts
                    .iter()
                    .map(|part| {
                        let (shape, half_extents_m) = match part.shape {
                            KinematicShape::Cuboid { half_extents_m } => {
                                ("box", half_extents_m.to_array())
                            }
                            KinematicShape::CapsuleZ {
                                half_length_m,
                                radius_m,
                            } => ("capsule_z", [radius_m, radius_m, half_length_m]),
                        };
                        TracedPart {
                            shape,
                            half_extents_m,
                            position_m: part.body_from_part.0.to_array(),
                            orientation_xyzw: part.body_from_part.1.to_array(),
                        }
                    })
                    .collect()
            })
            .collect();
    }

    fn record(&mut self, placed: &PlacedPusher) {
        self.steps.push(
            placed
                .poses
                .iter()
                .map(|(p, q)| [p.x, p.y, p.z, q.x, q.y, q.z, q.w])
                .collect(),
        );
    }
}

/// One push in physics; `trace`, when given, records the robot's motion.
fn simulate_push(
    scene: &Scene,
    command: &PushCommand,
    pusher: &Pusher,
    physics: &PhysicsConfig,
    from_joints: &Joints,
    mut trace: Option<&mut PushTrace>,
) -> Result<(Scene, PushOutcome), PushError> {
    let push = pusher.config();
    check_command(command, push, physics)?;
    let before: Vec<glam::Vec3> = scene.objects.iter().map(|o| o.position()).collect();
    let dropped_before = dropped_objects(scene, physics);
    let mut world = SceneWorld::new(scene, physics)?;
    // Blocked when the robot cannot stand at the start of the line: out of reach, or inside something.
    let Some(mut placed) = pusher.place(&mut world, scene, command, from_joints)? else {
        return Ok((scene.clone(), PushOutcome::nothing(scene, true)));
    };
    if let Some(trace) = trace.as_deref_mut() {
        trace.start(&placed);
    }
    let dt = physics.timestep_s;
    let line_start = pusher.line_start_m();
    let mut steps = 0usize;
    // In and through the push until the full length, a stall, or a pose the arm cannot reach.
    let mut reached = line_start;
    let mut stalled = false;
    for ds in trapezoid_positions(
        command.length_m - line_start,
        push.speed_mps,
        push.accel_mps2,
        dt,
    ) {
        if !pusher.move_to(&mut world, &mut placed, scene, command, line_start + ds)? {
            stalled = true;
            break;
        }
        world.step();
        steps += 1;
        if let Some(trace) = trace.as_deref_mut() {
            trace.record(&placed);
        }
        reached = line_start + ds;
        if world.deepest_contact_m() > push.stall_penetration_m {
            stalled = true;
            break;
        }
    }
    // Back out along the line to where it came in.
    for ds in trapezoid_positions(
        reached - line_start,
        push.retreat_speed_mps,
        push.accel_mps2,
        dt,
    ) {
        if !pusher.move_to(&mut world, &mut placed, scene, command, reached - ds)? {
            break;
        }
        world.step();
        steps += 1;
        if let Some(trace) = trace.as_deref_mut() {
            trace.record(&placed);
        }
    }
    for body in placed.bodies.drain(..) {
        world.remove_body(body);
    }
    let (settle_steps, _) = world.settle();
    steps += settle_steps;
    let mut after = scene.clone();
    world.write_poses(&mut after);
    // The solver can still throw an object (a rolling can's growing precession): such a push did not
    // happen as simulated, so it is reported and the scene stays as it was.
    if after.validate_values().is_err() {
        let outcome = PushOutcome {
            unstable: true,
            ..PushOutcome::nothing(scene, true)
        };
        return Ok((scene.clone(), outcome));
    }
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

/// Refuses a push whose numbers are out of range, or whose drive would take more physics steps than allowed,
/// before anything is simulated.
fn check_command(
    command: &PushCommand,
    push: &PushConfig,
    physics: &PhysicsConfig,
) -> Result<(), PushError> {
    check_each("push start_m", &command.start_m, -10.0, 10.0)?;
    check("push direction_rad", command.direction_rad, -100.0, 100.0)?;
    check("push length_m", command.length_m, 0.0, 1.0)?;
    // One physics step per timestep of the moves in and out: bound them before they start.
    let line_m = push.approach_m + push.lead_in_m + command.length_m;
    let move_s = |speed: f32| line_m / speed + speed / push.accel_mps2;
    let drive_steps =
        (move_s(push.speed_mps) + move_s(push.retreat_speed_mps)) / physics.timestep_s;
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
        unstable: false,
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
            unstable: false,
            stalled: false,
            deepest_overlap_m: 0.0,
            below_board_m: 0.0,
            steps: 0,
        }
    }
}

/// Executes a push in physics on the environment's current scene, the arm starting from where it stands, with
/// the pusher `push.body` names, held as `hold` says. Unless the push was blocked, the environment goes on in
/// the pushed scene (renderer and arm obstacles anew, the map kept as it is).
pub fn push_in_env(
    env: &mut ViewEnv,
    command: &PushCommand,
    push: &PushConfig,
    hold: &PushArmConfig,
) -> Result<PushOutcome, PushError> {
    let scene = env.scene().ok_or(EnvError::State("push before reset"))?;
    let pusher = Pusher::new(push, hold, env.setup().camera())?;
    let from_joints = env.joints().unwrap_or(HOME_JOINTS);
    let (after, outcome) =
        execute_push(scene, command, &pusher, env.setup().physics(), &from_joints)?;
    if !outcome.blocked {
        env.replace_scene(after)?;
    }
    Ok(outcome)
}
