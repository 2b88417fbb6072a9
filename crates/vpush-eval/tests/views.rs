//! The comparison of viewpoint planners as a planner author meets it.

use vpush_env::{Setup, SetupConfig};
use vpush_eval::{evaluate_views, EvalConfig, EvalError, Harness};
use vpush_sim::{CameraConfig, Scene};
use vpush_views::make_planner;

#[test]
fn evaluation_is_deterministic_per_seed() {
    let setup = Setup::new(SetupConfig {
        camera: CameraConfig {
            width: 160,
            height: 120,
            ..CameraConfig::default()
        },
        ..SetupConfig::default()
    })
    .expect("setup");
    let scene_for = |seed: u64| -> Result<Scene, EvalError> { Ok(setup.sample_scene(seed)?) };
    let on_done = || {};
    let harness = Harness {
        setup: &setup,
        scene_for: &scene_for,
        on_scene_done: &on_done,
        record: None,
    };
    let eval = EvalConfig {
        views: 2,
        candidates: 24,
        ..EvalConfig::default()
    };
    let factory = |name: &str| make_planner(name, &eval.gain);
    let run = || {
        evaluate_views(
            &harness,
            &eval,
            &factory,
            &["random", "rse", "gmc"],
            &[5, 6],
        )
        .expect("evaluates")
    };
    let ((a, a_timings), (b, _)) = (run(), run());
    // Timings are kept beside the report: the reports of two runs compare with `==`.
    assert_eq!(a, b);
    assert_eq!(a_timings.methods.len(), 3);
    assert_eq!(
        a_timings.episodes[0][0].plan_ms.len(),
        a.episodes[0][0].views
    );
    assert!(evaluate_views(&harness, &eval, &factory, &["clairvoyant"], &[5]).is_err());
    assert!(evaluate_views(&harness, &eval, &factory, &[], &[5]).is_err());
}

#[test]
fn the_oracle_reveals_at_least_as_much_with_its_first_view_as_any_planner() {
    let setup = Setup::new(SetupConfig {
        camera: CameraConfig::sized(160, 120),
        ..SetupConfig::default()
    })
    .expect("setup");
    let gain = vpush_views::GainConfig::default();
    for seed in [1_000_001, 1_000_002] {
        let scene = setup.sample_scene(seed).expect("scene");
        let arm = setup.arm(&scene);
        let candidates = vpush_views::sample_candidates(
            24,
            seed,
            &setup.env().action_space,
            setup.camera(),
            &gain,
            &arm,
        )
        .expect("candidates");
        let mut env = vpush_env::ViewEnv::new(&setup);
        let after_one_view = |name: &str, env: &mut vpush_env::ViewEnv| {
            let mut planner = make_planner(name, &gain).expect("planner");
            let (outcome, _) =
                vpush_views::run_episode(env, &scene, seed, planner.as_mut(), &candidates, 1)
                    .expect("episode");
            outcome.entropy_final
        };
        let oracle = after_one_view("oracle", &mut env);
        for other in ["random", "rse", "gmc"] {
            let theirs = after_one_view(other, &mut env);
            assert!(
                oracle <= theirs,
                "seed {seed}: oracle left {oracle}, {other} {theirs}"
            );
        }
    }
    // Outside an environment it has nothing to see, and says so.
    let map = setup.new_map().expect("map");
    let context = vpush_views::PlanContext {
        map: &map,
        current: &vpush_env::HOME_POSE,
        camera: setup.camera(),
        candidates: &[],
        visited: &[],
        step: 0,
        observation: None,
        world: None,
    };
    let mut oracle = vpush_views::Oracle;
    use vpush_views::ViewpointPlanner as _;
    assert!(oracle.plan(&context).is_err());
}
