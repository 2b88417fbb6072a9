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
    assert!(evaluate_views(&harness, &eval, &factory, &["oracle"], &[5]).is_err());
    assert!(evaluate_views(&harness, &eval, &factory, &[], &[5]).is_err());
}
