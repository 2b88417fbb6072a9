//! `vpush arm reach`: how much of the action space the UR5 can take as viewpoints, and how fast it decides.

use std::path::PathBuf;
use std::time::Instant;
use vpush_env::{world_from_tip, ArmInScene, MoveOutcome};

use anyhow::Result;
use clap::{Args, Subcommand};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use vpush_arm::HOME_JOINTS;
use vpush_sim::{sample_scene, Scene};

use crate::config::VpushConfig;
use crate::GIT_REV;

/// `vpush arm ...`.
#[derive(Debug, Args)]
pub struct ArmArgs {
    #[command(subcommand)]
    command: ArmCommand,
}

#[derive(Debug, Subcommand)]
enum ArmCommand {
    /// Sample the action space and report reachability, collision-free fractions and timings as JSON.
    Reach(ReachArgs),
}

/// Arguments of `vpush arm reach`.
#[derive(Debug, Args)]
pub struct ReachArgs {
    /// Actions sampled uniformly from the action space.
    #[arg(long, default_value_t = 10_000)]
    pub samples: usize,
    /// Sampled shelves the collision-free fraction and the 3P check are measured in.
    #[arg(long, default_value_t = 100)]
    pub scenes: u64,
    /// Seed of the samples and of the first scene.
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed: u64,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Serialize)]
struct ReachReport {
    git_rev: &'static str,
    seed: u64,
    samples: usize,
    scenes: u64,
    reachable_fraction: f64,
    collision_free_fraction_empty_shelf: f64,
    collision_free_fraction_sampled_shelves: f64,
    three_p_reachable_and_free_in_scenes: u64,
    ik_us_median: f64,
    check_us_median: f64,
    view_to_view_plan_ms_median: f64,
    straight_move_fraction: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs `vpush arm ...`.
pub fn run(args: &ArmArgs) -> Result<()> {
    match &args.command {
        ArmCommand::Reach(reach) => run_reach(reach),
    }
}

fn run_reach(args: &ReachArgs) -> Result<()> {
    if args.samples == 0 {
        anyhow::bail!("--samples must be at least 1");
    }
    if args.scenes == 0 {
        anyhow::bail!("--scenes must be at least 1");
    }
    let config = VpushConfig::load(args.config.as_deref())?;
    let space = &config.env.action_space;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let poses = (0..args.samples)
        .map(|_| space.to_pose(&std::array::from_fn(|_| rng.random_range(-1.0f32..=1.0))))
        .collect::<Result<Vec<_>, _>>()?;
    let empty = Scene {
        seed: None,
        shelf: config.shelf.clone(),
        settled: true,
        objects: Vec::new(),
    };
    let empty_arm = ArmInScene::new(&empty, &config.camera, config.env.motion.clone());
    let (mut ik_us, mut check_us, mut reachable, mut free_empty) =
        (Vec::new(), Vec::new(), 0usize, 0usize);
    let mut solutions = Vec::with_capacity(poses.len());
    for pose in &poses {
        let target = world_from_tip(pose)?;
        let t0 = Instant::now();
        let q = empty_arm
            .model()
            .arm()
            .inverse_nearest(&target, &HOME_JOINTS);
        ik_us.push(t0.elapsed().as_secs_f64() * 1e6);
        if let Some(q) = q {
            reachable += 1;
            let t1 = Instant::now();
            let hit = empty_arm.model().check(&q);
            check_us.push(t1.elapsed().as_secs_f64() * 1e6);
            free_empty += usize::from(hit.is_none());
        }
        solutions.push(q);
    }
    let (mut free_scene, mut tested_scene, mut three_p_ok) = (0usize, 0usize, 0u64);
    let (mut plan_ms, mut straight, mut moves) = (Vec::new(), 0usize, 0usize);
    let per_scene = (poses.len() / args.scenes.max(1) as usize).max(1);
    for k in 0..args.scenes {
        let scene = sample_scene(args.seed + k, &config.shelf, &config.scene, &config.physics)?;
        let arm = ArmInScene::new(&scene, &config.camera, config.env.motion.clone());
        let mut ok = true;
        let mut joints = HOME_JOINTS;
        for view in &config.three_p.views {
            match arm.move_to(&joints, view, k)? {
                MoveOutcome::Reached { joints: q, .. } => joints = q,
                _ => ok = false,
            }
        }
        three_p_ok += u64::from(ok);
        let start = (k as usize * per_scene) % poses.len().max(1);
        let mut current = HOME_JOINTS;
        for i in start..(start + per_scene).min(poses.len()) {
            if let Some(q) = solutions[i] {
                tested_scene += 1;
                if arm.model().check(&q).is_none() {
                    free_scene += 1;
                    let t0 = Instant::now();
                    let outcome = arm.move_to(&current, &poses[i], i as u64)?;
                    plan_ms.push(t0.elapsed().as_secs_f64() * 1e3);
                    moves += 1;
                    if let MoveOutcome::Reached {
                        joints, waypoints, ..
                    } = outcome
                    {
                        straight += usize::from(waypoints == 2);
                        current = joints;
                    }
                }
            }
        }
    }
    let report = ReachReport {
        git_rev: GIT_REV,
        seed: args.seed,
        samples: args.samples,
        scenes: args.scenes,
        reachable_fraction: reachable as f64 / poses.len().max(1) as f64,
        collision_free_fraction_empty_shelf: free_empty as f64 / poses.len().max(1) as f64,
        collision_free_fraction_sampled_shelves: free_scene as f64 / tested_scene.max(1) as f64
            * (reachable as f64 / poses.len().max(1) as f64),
        three_p_reachable_and_free_in_scenes: three_p_ok,
        ik_us_median: median(ik_us),
        check_us_median: median(check_us),
        view_to_view_plan_ms_median: median(plan_ms),
        straight_move_fraction: straight as f64 / moves.max(1) as f64,
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
