//! The oracle's gain of a view is what the environment measures when it takes that view.

use vpush_env::{Setup, SetupConfig, ViewEnv};
use vpush_sim::CameraConfig;
use vpush_views::{plan_next, sample_candidates, GainConfig, Oracle};

fn setup() -> Setup {
    Setup::new(SetupConfig {
        camera: CameraConfig::sized(160, 120),
        ..SetupConfig::default()
    })
    .expect("setup")
}

#[test]
fn the_oracles_gain_of_a_view_is_what_the_environment_then_reveals() {
    let setup = setup();
    let mut compared = 0;
    for seed in [3u64, 11] {
        let scene = setup.sample_scene(seed).expect("scene");
        let arm = setup.arm(&scene);
        let candidates = sample_candidates(
            24,
            seed,
            &setup.env().action_space,
            setup.camera(),
            &GainConfig::default(),
            &arm,
        )
        .expect("candidates");
        let mut env = ViewEnv::new(&setup);
        env.reset(&scene, seed).expect("reset");
        let mut visited = vec![false; candidates.len()];
        for step in 0..3 {
            let predicted = {
                let context = vpush_views::PlanContext {
                    map: env.map().expect("map"),
                    current: &env.pose().expect("pose"),
                    camera: setup.camera(),
                    candidates: &candidates,
                    visited: &visited,
                    step,
                    observation: None,
                    world: env.world(),
                };
                Oracle.candidate_gains(&context).expect("gains")
            };
            let planned =
                plan_next(&env, &mut Oracle, &candidates, &mut visited, step).expect("plans");
            let chosen = planned.candidate.expect("a candidate");
            let k = predicted.0.iter().position(|&i| i == chosen).expect("open");
            let before = env.map().expect("map").unknown_cell_count() as i64;
            let action = env.action_space().to_action(&planned.pose);
            let result = env.step(&action).expect("steps");
            let after = env.map().expect("map").unknown_cell_count() as i64;
            if result.info.collision {
                continue;
            }
            assert_eq!(
                predicted.1[k] as i64,
                before - after,
                "seed {seed}, step {step}: the oracle's gain of the view it chose"
            );
            compared += 1;
            if result.terminated || result.truncated {
                break;
            }
        }
    }
    assert!(compared >= 3, "only {compared} views compared");
}
