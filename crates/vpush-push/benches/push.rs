//! The physics of one push: 5 cm into a sampled scene's object, in along the push line, through and out, and
//! the settle, with the whole gripper on the arm and with the lone finger.
//!
//! And the lookahead scorer's decision: every executable proposal of a GMC-mapped scene forecast from the 3P
//! views and the episode's.
//!
//! `cargo bench -p vpush-push --bench push`

use criterion::{criterion_group, criterion_main, Criterion};
use vpush_arm::HOME_JOINTS;
use vpush_env::{Setup, SetupConfig, ViewEnv};
use vpush_push::{
    executable_pushes, execute_push, propose_pushes, run_first_views, with_shorter_pushes,
    LookaheadConfig, LookaheadPushScorer, PipelineConfig, PushArmConfig, PushCommand, PushConfig,
    PushContext, PushScorer, PushUtility, Pusher, PusherBody,
};
use vpush_sim::{sample_scene, CameraConfig, PhysicsConfig, SceneSamplerConfig, ShelfGeometry};
use vpush_views::{make_planner, GainConfig};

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

fn lookahead_decision(c: &mut Criterion) {
    let setup = Setup::new(SetupConfig::default()).expect("setup");
    let config = PipelineConfig::default();
    let gain = GainConfig::default();
    let seed = 1_000_003;
    let scene = setup.sample_scene(seed).expect("scene");
    let mut env = ViewEnv::new(&setup);
    let mut planner = make_planner("gmc", &gain).expect("gmc");
    let (views, _) =
        run_first_views(&mut env, &scene, seed, planner.as_mut(), &config, &gain).expect("views");
    let (map, arm, joints) = (
        env.map().expect("map"),
        env.arm().expect("arm"),
        env.joints().expect("joints"),
    );
    let board_z = map.config().board_top_z_m;
    let mut scorer = LookaheadPushScorer::new(
        LookaheadConfig::default(),
        PushUtility::default(),
        &gain,
        setup.camera(),
        setup.views_3p(),
    )
    .expect("scorer");
    // As the pipeline offers them: every proposal, and its shorter versions where the scorer weighs them.
    let proposals = with_shorter_pushes(
        propose_pushes(map, &config.proposals, config.push.approach_m).expect("proposals"),
        scorer.shorter_pushes(),
    );
    let executable = executable_pushes(arm, &joints, proposals, &config.push, &config.arm, board_z)
        .expect("executable");
    let context = PushContext {
        map,
        proposals: &executable,
        views: &views.poses,
    };
    assert!(scorer.choose(&context).expect("choice").is_some());
    c.bench_function(
        &format!(
            "lookahead_decision_{}_proposals_{}_views",
            executable.len(),
            views.poses.len() + setup.views_3p().len()
        ),
        |b| b.iter(|| scorer.choose(&context)),
    );
}

criterion_group!(benches, push_physics, lookahead_decision);
criterion_main!(benches);
