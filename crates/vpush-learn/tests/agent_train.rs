//! The training loop against the real environment: a checkpoint taken mid-episode resumes bit for bit.

use std::sync::Arc;

use vpush_env::{Setup, SetupConfig, ViewEnv};
use vpush_learn::{AgentTrainConfig, AgentTrainer, TqcConfig, Vae, VaeConfig, VaeEncoder};
use vpush_sim::CameraConfig;

fn envs(vae: &Arc<Vae>, n: usize) -> Vec<ViewEnv> {
    let camera = CameraConfig {
        width: 160,
        height: 120,
        ..CameraConfig::default()
    };
    let setup = Setup::new(SetupConfig {
        camera,
        ..SetupConfig::default()
    })
    .expect("setup");
    (0..n)
        .map(|_| {
            let mut env = ViewEnv::new(&setup);
            env.set_encoder(Box::new(VaeEncoder::new(vae.clone()).expect("encoder")));
            env
        })
        .collect()
}

fn config() -> AgentTrainConfig {
    AgentTrainConfig {
        tqc: TqcConfig {
            hidden: vec![32, 32],
            batch: 16,
            buffer: 500,
            ..TqcConfig::default()
        },
        steps: 40,
        workers: 2,
        learning_starts: 6,
        steps_per_update: 1,
        scene_seed_start: 500,
        seed: 3,
    }
}

#[test]
fn a_resumed_run_takes_the_same_actions_and_reports_the_same_losses() {
    let vae = Arc::new(
        Vae::new(
            VaeConfig {
                channels: [4, 4, 8, 8],
                ..VaeConfig::default()
            },
            1,
        )
        .expect("vae"),
    );
    let mut trainer = AgentTrainer::new(config(), envs(&vae, 2)).expect("trainer");
    for _ in 0..5 {
        trainer.iterate().expect("iterate");
    }
    let dir = std::env::temp_dir().join(format!("vpush-agent-{}", std::process::id()));
    trainer.save_checkpoint(&dir).expect("save");
    let original: Vec<_> = (0..4)
        .map(|_| trainer.iterate().expect("iterate"))
        .collect();
    let mut resumed = AgentTrainer::resume(&dir, envs(&vae, 2)).expect("resume");
    assert_eq!(resumed.env_steps(), 10);
    let continued: Vec<_> = (0..4)
        .map(|_| resumed.iterate().expect("iterate"))
        .collect();
    assert!(
        original.iter().any(|r| !r.updates.is_empty()),
        "the compared iterations include gradient updates"
    );
    assert_eq!(original, continued);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn training_seeds_may_not_reach_the_evaluation_scenes() {
    let vae = Arc::new(Vae::new(VaeConfig::default(), 1).expect("vae"));
    let bad = AgentTrainConfig {
        scene_seed_start: 999_990,
        ..config()
    };
    let error = AgentTrainer::new(bad, envs(&vae, 2))
        .err()
        .expect("seeds overlap the evaluation");
    assert!(error.to_string().contains("evaluation"), "{error}");
}
