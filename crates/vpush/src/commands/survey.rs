//! `vpush survey`: 3P coverage over many scenes, at one or more render resolutions, as JSON.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use rayon::prelude::*;
use serde::Serialize;

use crate::config::VpushConfig;
use crate::scenes::prepare_scene;
use crate::GIT_REV;

/// Arguments of `vpush survey`.
#[derive(Debug, Args)]
pub struct SurveyArgs {
    /// Number of scenes.
    #[arg(long, default_value_t = 20)]
    pub scenes: u64,
    /// Seed of the first scene; scene i has seed `seed_start + i`.
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed_start: u64,
    /// Render resolutions to compare, as WIDTHxHEIGHT, comma-separated (default: the configured one).
    #[arg(long, value_delimiter = ',')]
    pub resolutions: Vec<String>,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Serialize)]
struct ResolutionSummary {
    width: u32,
    height: u32,
    coverage_mean: f64,
    coverage_min: f64,
    coverage_max: f64,
    coverage: Vec<f64>,
}

#[derive(Serialize)]
struct SurveyReport {
    git_rev: &'static str,
    seeds: Vec<u64>,
    config: VpushConfig,
    resolutions: Vec<ResolutionSummary>,
    /// Largest |coverage difference| per scene between the first resolution and each other one, percentage
    /// points.
    max_abs_difference_pp: Vec<f64>,
}

fn parse_resolution(text: &str) -> Result<(u32, u32)> {
    let bad = || {
        anyhow::anyhow!(
            "--resolutions: '{text}' is not WIDTHxHEIGHT in whole pixels (for example 640x480)"
        )
    };
    let (w, h) = text.split_once('x').ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

/// Runs 3P on every scene at every resolution and prints the report as JSON.
pub fn run(args: &SurveyArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    if args.scenes == 0 {
        bail!("--scenes must be at least 1");
    }
    let resolutions: Vec<(u32, u32)> = if args.resolutions.is_empty() {
        vec![(config.camera.width, config.camera.height)]
    } else {
        args.resolutions
            .iter()
            .map(|r| parse_resolution(r))
            .collect::<Result<_>>()?
    };
    let seeds =
        vpush_core::SeedRange::bounded(args.seed_start, args.scenes, 1_000_000, "scenes")?.to_vec();
    let setup = config.setup()?;
    let setups: Vec<vpush_env::Setup> = resolutions
        .iter()
        .map(|&(width, height)| {
            let mut c = config.clone();
            c.camera.width = width;
            c.camera.height = height;
            c.setup()
        })
        .collect::<Result<_>>()?;
    // Scene-major, so each scene is sampled once for all resolutions.
    let per_scene: Vec<Vec<f64>> = seeds
        .par_iter()
        .map(|&seed| -> Result<Vec<f64>> {
            let scene = prepare_scene(&setup, seed, None)?.scene;
            let coverages = setups
                .iter()
                .map(|s| {
                    let (renderer, arm) = (s.renderer(&scene)?, s.arm(&scene));
                    let run = vpush_env::run_three_p(s, &renderer, &arm, seed)?;
                    Ok(f64::from(run.map.coverage()))
                })
                .collect::<Result<Vec<f64>>>()?;
            Ok(coverages)
        })
        .collect::<Result<_>>()?;
    // In seed order, after the parallel part; the JSON report goes to stdout.
    for (seed, coverages) in seeds.iter().zip(&per_scene) {
        let text: Vec<String> = coverages
            .iter()
            .map(|c| format!("{:.2} %", 100.0 * c))
            .collect();
        eprintln!("seed {seed}: 3P coverage {}", text.join(", "));
    }
    let summaries: Vec<ResolutionSummary> = resolutions
        .iter()
        .enumerate()
        .map(|(k, &(width, height))| {
            let coverage: Vec<f64> = per_scene.iter().map(|s| s[k]).collect();
            ResolutionSummary {
                width,
                height,
                coverage_mean: coverage.iter().sum::<f64>() / coverage.len() as f64,
                coverage_min: coverage.iter().copied().fold(f64::INFINITY, f64::min),
                coverage_max: coverage.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                coverage,
            }
        })
        .collect();
    let max_abs_difference_pp = (1..resolutions.len())
        .map(|k| {
            per_scene
                .iter()
                .map(|s| 100.0 * (s[k] - s[0]).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let report = SurveyReport {
        git_rev: GIT_REV,
        seeds,
        config,
        resolutions: summaries,
        max_abs_difference_pp,
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
