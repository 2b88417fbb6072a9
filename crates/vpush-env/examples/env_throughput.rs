//! Steps per second of the viewpoint environment alone, on a given action sequence: what the Python
//! package's overhead is measured against (`python/benchmarks/steps_per_second.py` writes the actions and
//! runs the same episodes from Python).
//!
//! `cargo run --release -p vpush-env --example env_throughput -- ACTIONS.f32 STEPS WIDTH HEIGHT`
//!
//! `ACTIONS.f32` holds little-endian f32 actions, five per step, used in order (and from the start again when
//! they run out); episode k is the scene of seed k, reset when the last step ended it. Prints one JSON line.

use std::time::Instant;

use vpush_env::{Setup, SetupConfig, ViewEnv};
use vpush_sim::CameraConfig;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, steps, width, height] = args.as_slice() else {
        return Err("usage: env_throughput ACTIONS.f32 STEPS WIDTH HEIGHT".into());
    };
    let bytes = std::fs::read(path)?;
    let actions: Vec<[f32; 5]> = bytes
        .chunks_exact(20)
        .map(|c| {
            std::array::from_fn(|k| {
                f32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]])
            })
        })
        .collect();
    if actions.is_empty() {
        return Err("no actions in the file".into());
    }
    let steps: usize = steps.parse()?;
    let camera = CameraConfig {
        width: width.parse()?,
        height: height.parse()?,
        ..CameraConfig::default()
    };
    let setup = Setup::new(SetupConfig {
        camera,
        ..SetupConfig::default()
    })?;
    let mut env = ViewEnv::new(&setup);
    let start = Instant::now();
    let (mut episodes, mut done, mut step_s) = (0u64, true, 0.0);
    for t in 0..steps {
        if done {
            env.reset_seed(episodes)?;
            episodes += 1;
        }
        let s = Instant::now();
        let result = env.step(&actions[t % actions.len()])?;
        step_s += s.elapsed().as_secs_f64();
        done = result.terminated || result.truncated;
    }
    let wall = start.elapsed().as_secs_f64();
    println!(
        "{{\"steps\": {steps}, \"episodes\": {episodes}, \"wall_s\": {wall:.4}, \"steps_per_s\": {:.2}, \"step_ms\": {:.3}}}",
        steps as f64 / wall,
        1e3 * step_s / steps as f64
    );
    Ok(())
}
