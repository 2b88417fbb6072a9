//! Times the environment's pieces: scene sampling, reset (3P), and a random step, at a given resolution.
//!
//! `cargo run --release -p vpush-env --example env_timing -- 320 240`

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_env::{Setup, SetupConfig, ViewEnv};
use vpush_sim::CameraConfig;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let camera = CameraConfig {
        width: args.first().copied().unwrap_or(320) as u32,
        height: args.get(1).copied().unwrap_or(240) as u32,
        ..CameraConfig::default()
    };
    let setup = Setup::new(SetupConfig {
        camera,
        ..SetupConfig::default()
    })?;
    let mut env = ViewEnv::new(&setup);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut sample_ms, mut reset_ms, mut step_ms, mut steps) = (0.0, 0.0, 0.0, 0usize);
    let episodes = 20;
    for seed in 0..episodes {
        let t = Instant::now();
        let scene = setup.sample_scene(seed)?;
        sample_ms += t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        env.reset(&scene, seed)?;
        reset_ms += t.elapsed().as_secs_f64() * 1e3;
        loop {
            let action: [f32; 5] = std::array::from_fn(|_| rng.random_range(-1.0f32..=1.0));
            let t = Instant::now();
            let r = env.step(&action)?;
            step_ms += t.elapsed().as_secs_f64() * 1e3;
            steps += 1;
            if r.terminated || r.truncated {
                break;
            }
        }
    }
    let n = episodes as f64;
    println!(
        "sample_scene {:.1} ms, reset {:.1} ms, step {:.2} ms ({} steps, {:.1} per episode)",
        sample_ms / n,
        reset_ms / n,
        step_ms / steps as f64,
        steps,
        steps as f64 / n
    );
    Ok(())
}
