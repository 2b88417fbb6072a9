//! Pushes in physics: nothing moves when the pusher meets nothing, a pushed can moves about the push length
//! along the push, and no push leaves objects inside each other or the board.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_push::{execute_push, PushCommand, PushConfig};
use vpush_sim::{sample_scene, settle, PhysicsConfig, Scene, SceneSamplerConfig, ShelfGeometry};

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
    let (_, outcome) = execute_push(
        &scene,
        &command,
        &PushConfig::default(),
        &PhysicsConfig::default(),
    )
    .expect("push runs");
    assert!(!outcome.blocked);
    assert!(outcome.moved.is_empty(), "{outcome:?}");
    assert!(outcome.total_displacement_m < 1e-3, "{outcome:?}");
    assert!(outcome.dropped.is_empty());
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
    let (after, outcome) = execute_push(
        &scene,
        &command,
        &PushConfig::default(),
        &PhysicsConfig::default(),
    )
    .expect("push runs");
    let moved = after.objects[0].position() - can;
    assert!(
        (0.03..=0.065).contains(&moved.y) && moved.x.abs() < 0.015,
        "the can moved by {moved:?}"
    );
    assert_eq!(outcome.moved, vec![0], "the other can stays: {outcome:?}");
    assert!(outcome.dropped.is_empty());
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
            let (_, outcome) = execute_push(&scene, &command, &PushConfig::default(), &physics)
                .expect("push runs");
            executed += usize::from(!outcome.blocked);
            assert!(
                outcome.deepest_overlap_m < 0.003,
                "seed {seed}: {outcome:?}"
            );
            assert!(outcome.below_board_m < 0.002, "seed {seed}: {outcome:?}");
        }
    }
    assert!(executed >= 6, "most pushes could start: {executed} of 12");
}

#[test]
fn a_nan_push_is_an_error() {
    let command = PushCommand {
        start_m: [f32::NAN, 0.8],
        direction_rad: 0.0,
        length_m: 0.05,
    };
    assert!(execute_push(
        &two_cans(),
        &command,
        &PushConfig::default(),
        &PhysicsConfig::default()
    )
    .is_err());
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
        execute_push(&scene, &command, &PushConfig::default(), &physics).expect("push runs");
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
