//! Pushes in physics, with the whole gripper and with the lone finger: nothing moves when the pusher meets
//! nothing, a pushed can moves about the push length along the push, no push leaves objects inside each other
//! or the board, an off-centre push turns a box, and the gripper's body tips what the finger passes by.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_arm::HOME_JOINTS;
use vpush_push::{
    execute_push, PushArmConfig, PushCommand, PushConfig, PushError, PushOutcome, Pusher,
    PusherBody,
};
use vpush_sim::{
    sample_scene, settle, CameraConfig, FrictionChoice, PhysicsConfig, Scene, SceneSamplerConfig,
    ShelfGeometry,
};

/// The default pusher of `body`.
fn pusher(body: PusherBody) -> Pusher {
    let push = PushConfig {
        body,
        ..PushConfig::default()
    };
    Pusher::new(&push, &PushArmConfig::default(), &CameraConfig::default()).expect("valid pusher")
}

/// Pushes with `body` from the arm's home configuration.
fn push_with(
    body: PusherBody,
    scene: &Scene,
    command: &PushCommand,
    physics: &PhysicsConfig,
) -> Result<(Scene, PushOutcome), PushError> {
    execute_push(scene, command, &pusher(body), physics, &HOME_JOINTS)
}

const BODIES: [PusherBody; 2] = [PusherBody::Gripper, PusherBody::Finger];

fn two_cans() -> Scene {
    let mut scene = Scene::from_json(
        r#"{"objects": [{"name": "tomato_soup_can", "position_m": [0.0, 0.85]},
                        {"name": "master_chef_can", "position_m": [0.25, 0.95]}]}"#,
    )
    .expect("valid scene");
    settle(&mut scene, &PhysicsConfig::default()).expect("settles");
    scene
}

#[test]
fn a_push_into_free_space_moves_nothing() {
    let scene = two_cans();
    let command = PushCommand {
        start_m: [-0.25, 0.85],
        direction_rad: std::f32::consts::FRAC_PI_2,
        length_m: 0.05,
    };
    for body in BODIES {
        let (_, outcome) =
            push_with(body, &scene, &command, &PhysicsConfig::default()).expect("push runs");
        assert!(!outcome.blocked, "{body:?}");
        assert!(outcome.moved.is_empty(), "{body:?}: {outcome:?}");
        assert!(outcome.total_displacement_m < 1e-3, "{body:?}: {outcome:?}");
        assert!(outcome.dropped.is_empty());
    }
}

#[test]
fn the_gripper_coming_in_between_two_neighbours_moves_neither() {
    // Two sugar boxes turned side-on either side of the push line, their faces 4.9 cm from it, where the
    // gripper's body reaches 4.25 cm: the whole way in, through and out passes 6.5 mm from each.
    let mut scene = Scene::from_json(
        r#"{"objects": [{"name": "sugar_box", "position_m": [-0.068, 0.80], "yaw_deg": 90},
                        {"name": "sugar_box", "position_m": [0.068, 0.80], "yaw_deg": 90}]}"#,
    )
    .expect("valid scene");
    settle(&mut scene, &PhysicsConfig::default()).expect("settles");
    let command = PushCommand {
        start_m: [0.0, 0.80],
        direction_rad: std::f32::consts::FRAC_PI_2,
        length_m: 0.1,
    };
    let (_, outcome) = push_with(
        PusherBody::Gripper,
        &scene,
        &command,
        &PhysicsConfig::default(),
    )
    .expect("push runs");
    assert!(!outcome.blocked && !outcome.stalled, "{outcome:?}");
    assert!(outcome.total_displacement_m < 1e-3, "{outcome:?}");
}

#[test]
fn a_pushed_can_moves_about_the_push_length_along_the_push() {
    let scene = two_cans();
    let can = scene.objects[0].position();
    let radius = 0.0335;
    // From the can's front (the -y side), 5 cm into the shelf.
    let command = PushCommand {
        start_m: [can.x, can.y - radius],
        direction_rad: std::f32::consts::FRAC_PI_2,
        length_m: 0.05,
    };
    for body in BODIES {
        let (after, outcome) =
            push_with(body, &scene, &command, &PhysicsConfig::default()).expect("push runs");
        let moved = after.objects[0].position() - can;
        assert!(
            (0.03..=0.065).contains(&moved.y) && moved.x.abs() < 0.015,
            "{body:?}: the can moved by {moved:?}"
        );
        assert_eq!(
            outcome.moved,
            vec![0],
            "{body:?}: the other can stays: {outcome:?}"
        );
        assert!(outcome.dropped.is_empty());
    }
}

#[test]
fn random_pushes_leave_no_object_inside_another_or_the_board() {
    let physics = PhysicsConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut executed = 0;
    for seed in 0..4 {
        let scene = sample_scene(
            seed,
            &ShelfGeometry::default(),
            &SceneSamplerConfig::default(),
            &physics,
        )
        .expect("scene");
        for _ in 0..3 {
            let target = scene.objects[rng.random_range(0..scene.objects.len())].position();
            let angle: f32 = rng.random_range(0.0..std::f32::consts::TAU);
            let command = PushCommand {
                start_m: [target.x - 0.04 * angle.cos(), target.y - 0.04 * angle.sin()],
                direction_rad: angle,
                length_m: 0.05,
            };
            for body in BODIES {
                let (_, outcome) = push_with(body, &scene, &command, &physics).expect("push runs");
                executed += usize::from(!outcome.blocked);
                assert!(
                    outcome.deepest_overlap_m < 0.003,
                    "seed {seed}, {body:?}: {outcome:?}"
                );
                assert!(
                    outcome.below_board_m < 0.002,
                    "seed {seed}, {body:?}: {outcome:?}"
                );
            }
        }
    }
    assert!(executed >= 12, "most pushes could start: {executed} of 24");
}

#[test]
fn a_nan_push_is_an_error() {
    let command = PushCommand {
        start_m: [f32::NAN, 0.8],
        direction_rad: 0.0,
        length_m: 0.05,
    };
    for body in BODIES {
        assert!(push_with(body, &two_cans(), &command, &PhysicsConfig::default()).is_err());
    }
}

#[test]
fn a_can_tipping_against_a_box_does_not_sink_into_it() {
    // Seed 12's chips can, pushed diagonally into the cracker box behind it: with rapier's contact recycling
    // (5 cm of drift before a pair is updated) the tipping can sank 2.3 cm into the box.
    let physics = PhysicsConfig::default();
    let scene = sample_scene(
        12,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &physics,
    )
    .expect("scene");
    let command = PushCommand {
        start_m: [0.039, 0.785],
        direction_rad: std::f32::consts::FRAC_PI_4,
        length_m: 0.05,
    };
    let (after, outcome) =
        push_with(PusherBody::Gripper, &scene, &command, &physics).expect("push runs");
    assert!(
        !outcome.moved.is_empty(),
        "the push reaches the can: {outcome:?}"
    );
    let overlap = after
        .deepest_overlap()
        .expect("shapes")
        .map_or(0.0, |(_, _, d)| d);
    assert!(overlap < 0.003, "objects {overlap} m inside each other");
}

#[test]
fn coulomb_friction_turns_a_box_pushed_near_its_end() {
    // A cracker box lying across the push line (16 cm wide), pushed 6 cm from its centre. With one friction
    // cone per contact point, sliding and turning share the board's friction and the box turns about 20
    // degrees; rapier's simplified model limits turning on its own and the box slides straight.
    let yaw_after = |friction_model| {
        let physics = PhysicsConfig {
            friction_model,
            ..PhysicsConfig::default()
        };
        let mut scene = Scene::from_json(
            r#"{"objects": [{"name": "cracker_box", "position_m": [0.0, 0.85]}]}"#,
        )
        .expect("valid scene");
        settle(&mut scene, &physics).expect("settles");
        let command = PushCommand {
            start_m: [0.06, 0.82],
            direction_rad: std::f32::consts::FRAC_PI_2,
            length_m: 0.06,
        };
        let (after, _) =
            push_with(PusherBody::Finger, &scene, &command, &physics).expect("push runs");
        let (yaw, _, _) = after.objects[0].orientation().to_euler(glam::EulerRot::ZYX);
        yaw.to_degrees()
    };
    let coulomb = yaw_after(FrictionChoice::Coulomb);
    let simplified = yaw_after(FrictionChoice::Simplified);
    // Pushed at its +x end toward +y, the box turns counter-clockwise.
    assert!(
        (12.0..35.0).contains(&coulomb),
        "Coulomb: turned {coulomb} degrees"
    );
    assert!(
        simplified.abs() < 3.0,
        "simplified: turned {simplified} degrees"
    );
}

#[test]
fn the_gripper_body_tips_a_tall_box_beside_the_push_that_the_finger_passes() {
    // A sugar box (3.8 cm deep, 17.5 cm tall) beside the push line: its near face 3.5 cm from the line, out
    // of the fingers' way (2.5 cm) and in the gripper body's (4.25 cm). The body meets it 2.5 to 8.5 cm up,
    // above the 4.8 cm where an upright box of that depth tips at friction 0.5, and it falls; the lone finger
    // passes it by.
    let physics = PhysicsConfig::default();
    let mut scene =
        Scene::from_json(r#"{"objects": [{"name": "sugar_box", "position_m": [0.08, 0.85]}]}"#)
            .expect("valid scene");
    settle(&mut scene, &physics).expect("settles");
    let command = PushCommand {
        start_m: [0.0, 0.78],
        direction_rad: std::f32::consts::FRAC_PI_2,
        length_m: 0.2,
    };
    let (gripper_after, gripper) =
        push_with(PusherBody::Gripper, &scene, &command, &physics).expect("push runs");
    assert_eq!(gripper.dropped, vec![0], "{gripper:?}");
    assert!(gripper_after.objects[0].tilt_rad().to_degrees() > 45.0);
    let (finger_after, finger) =
        push_with(PusherBody::Finger, &scene, &command, &physics).expect("push runs");
    assert!(
        finger.dropped.is_empty() && finger.total_displacement_m < 1e-3,
        "{finger:?}"
    );
    assert!(finger_after.objects[0].tilt_rad().to_degrees() < 1.0);
}

#[test]
fn a_gripper_that_would_start_inside_an_object_is_blocked() {
    // The line starts 8 cm behind the start (approach and lead-in): a can standing there blocks it.
    let scene = two_cans();
    let can = scene.objects[0].position();
    let command = PushCommand {
        start_m: [can.x, can.y + 0.08],
        direction_rad: std::f32::consts::FRAC_PI_2,
        length_m: 0.05,
    };
    let (after, outcome) = push_with(
        PusherBody::Gripper,
        &scene,
        &command,
        &PhysicsConfig::default(),
    )
    .expect("push runs");
    assert!(outcome.blocked, "{outcome:?}");
    assert_eq!(after, scene, "nothing moved");
}
