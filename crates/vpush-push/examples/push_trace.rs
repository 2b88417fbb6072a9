//! The first push of each scene with its robot motion, for replaying in another simulator
//! (`scripts/pybullet-push-crosscheck.py`): for each seed, 3P maps the scene, one of the pushes the arm can
//! execute is drawn (seeded), simulated with the configured pusher, and one JSON line is written with the
//! scene before the push, the command, the physics settings, the robot's motion (`PushTrace`) and what vpush
//! measured.
//!
//! `cargo run --release -p vpush-push --example push_trace -- FIRST_SEED COUNT OUT.jsonl [finger|gripper]`

use std::io::Write;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_env::{Setup, SetupConfig, ViewEnv};
use vpush_push::{
    executable_pushes, execute_push_traced, propose_pushes, PipelineConfig, PushConfig, Pusher,
    PusherBody,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: push_trace FIRST_SEED COUNT OUT.jsonl [finger|gripper]";
    let (first, count, out) = match args.as_slice() {
        [a, b, c, ..] => (a.parse::<u64>()?, b.parse::<u64>()?, c.clone()),
        _ => return Err(usage.into()),
    };
    let body = match args.get(3).map(String::as_str) {
        None | Some("gripper") => PusherBody::Gripper,
        Some("finger") => PusherBody::Finger,
        Some(other) => return Err(format!("{other}: {usage}").into()),
    };
    let setup = Setup::new(SetupConfig::default())?;
    let config = PipelineConfig {
        push: PushConfig {
            body,
            ..PushConfig::default()
        },
        ..PipelineConfig::default()
    };
    let pusher = Pusher::new(&config.push, &config.arm, setup.camera())?;
    let mut env = ViewEnv::new(&setup);
    let mut file = std::io::BufWriter::new(std::fs::File::create(&out)?);
    for seed in first..first + count {
        let scene = setup.sample_scene(seed)?;
        env.reset(&scene, seed)?;
        let (Some(map), Some(arm), Some(joints)) = (env.map(), env.arm(), env.joints()) else {
            return Err("no map after reset".into());
        };
        let board_z = map.config().board_top_z_m;
        let proposals = propose_pushes(map, &config.proposals, config.push.approach_m)?;
        let executable =
            executable_pushes(arm, &joints, proposals, &config.push, &config.arm, board_z)?;
        if executable.is_empty() {
            continue;
        }
        let pick = ChaCha8Rng::seed_from_u64(seed).random_range(0..executable.len());
        let command = executable[pick].command();
        let (after, outcome, trace) =
            execute_push_traced(&scene, &command, &pusher, setup.physics(), &joints)?;
        let line = serde_json::json!({
            "seed": seed,
            "body": body,
            "scene": scene,
            "command": command,
            "physics": setup.physics(),
            "trace": trace,
            "outcome": outcome,
            "after": after.objects.iter().map(|o| o.position_m).collect::<Vec<_>>(),
        });
        writeln!(file, "{line}")?;
        eprintln!(
            "seed {seed}: {} steps, displacement {:.4} m",
            outcome.steps, outcome.total_displacement_m
        );
    }
    Ok(())
}
