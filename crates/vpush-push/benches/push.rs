//! The physics of one push: 5 cm into a sampled scene's object, in along the push line, through and out, and
//! the settle, with the whole gripper on the arm and with the lone finger.
//!
//! `cargo bench -p vpush-push --bench push`

use criterion::{criterion_group, criterion_main, Criterion};
use vpush_arm::HOME_JOINTS;
use vpush_push::{execute_push, PushArmConfig, PushCommand, PushConfig, Pusher, PusherBody};
use vpush_sim::{sample_scene, CameraConfig, PhysicsConfig, SceneSamplerConfig, ShelfGeometry};

fn push_physics(c: &mut Criterion) {
    let physics = PhysicsConfig::default();
    let scene = sample_scene(
        1,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &physics,
    )
    .expect("scene");
    // The frontmost object, pushed straight into the shelf from its front face.
    let target = scene
        .objects
        .iter()
        .min_by(|a, b| a.position_m[1].total_cmp(&b.position_m[1]))
        .expect("objects");
    let (min, _) = target
        .shape
        .world_aabb(target.position(), target.orientation());
    let command = PushCommand {
        start_m: [target.position_m[0], min.y],
        direction_rad: std::f32::consts::FRAC_PI_2,
        length_m: 0.05,
    };
    let mut group = c.benchmark_group("push");
    for (name, body) in [
        ("gripper", PusherBody::Gripper),
        ("finger", PusherBody::Finger),
    ] {
        let push = PushConfig {
            body,
            ..PushConfig::default()
        };
        let pusher = Pusher::new(&push, &PushArmConfig::default(), &CameraConfig::default())
            .expect("pusher");
        let (_, outcome) =
            execute_push(&scene, &command, &pusher, &physics, &HOME_JOINTS).expect("push runs");
        assert!(
            !outcome.blocked && !outcome.moved.is_empty(),
            "{name}: {outcome:?}"
        );
        group.bench_function(format!("physics_5cm_{name}"), |b| {
            b.iter(|| execute_push(&scene, &command, &pusher, &physics, &HOME_JOINTS))
        });
    }
    group.finish();
}

criterion_group!(benches, push_physics);
criterion_main!(benches);
