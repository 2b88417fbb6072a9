//! `vpush dataset maps`: maps recorded from episodes (random actions, and other planners for variety), sharded by
//! seed range, in the compact `vpush-maps/1` format. `vpush dataset pushes`: every push proposal of a scene
//! simulated after viewpoint planning and measured, in the `vpush-pushes/1` format. `vpush dataset views`
//! ([`views`]): the true gain of every candidate view, in the `vpush-view-gains/1` format.

use std::path::{Path, PathBuf};
use vpush_env::{Setup, ViewEnv};
use vpush_formats::{
    DatasetHeader, DatasetWriter, MapSnapshot, PushDatasetHeader, PushDatasetWriter,
};
use vpush_push::{measure_scene_pushes, PushSample, PushSanity};
use vpush_views::{make_planner, plan_next, sample_candidates};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde_json::json;
use vpush_core::{AtomicFile, OutputLock, SeedRange};
use vpush_map::OccupancyHeightMap;

use crate::config::VpushConfig;
use crate::ui::progress_bar;
use crate::GIT_REV;

mod views;

/// `vpush dataset ...`.
#[derive(Debug, Args)]
pub struct DatasetArgs {
    #[command(subcommand)]
    command: DatasetCommand,
}

#[derive(Debug, Subcommand)]
enum DatasetCommand {
    /// Record maps from episodes into a shard file.
    Maps(MapsArgs),
    /// Simulate and measure every push proposal of scenes after viewpoint planning, into a shard file.
    Pushes(PushesArgs),
    /// Label every candidate view of scenes with the unknown cells it reveals, into a shard file.
    Views(views::ViewsArgs),
}

/// Arguments of `vpush dataset pushes`.
#[derive(Debug, Args)]
pub struct PushesArgs {
    /// Scenes in the whole dataset (over all shards).
    #[arg(long, default_value_t = 20)]
    pub scenes: u64,
    /// Seed of the first scene. Keep training seeds apart from the evaluation's (which start at 1000000).
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed_start: u64,
    /// This process's shard, as i/n: it measures the i-th of n contiguous seed ranges.
    #[arg(long, default_value = "0/1")]
    pub shard: String,
    /// The viewpoint planner that maps each scene before the pushes are measured.
    #[arg(long, default_value = "gmc")]
    pub planner: String,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/pushes")]
    pub out: PathBuf,
}

/// Arguments of `vpush dataset maps`.
#[derive(Debug, Args)]
pub struct MapsArgs {
    /// Episodes in the whole dataset (over all shards).
    #[arg(long, default_value_t = 100)]
    pub episodes: u64,
    /// Seed of the first episode. Keep training seeds apart from the evaluation's (which start at 1000000).
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed_start: u64,
    /// This process's shard, as i/n: it records the i-th of n contiguous seed ranges.
    #[arg(long, default_value = "0/1")]
    pub shard: String,
    /// Steps per episode after 3P (a map is recorded after 3P and after every step).
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Who acts, cycled over episodes: `random` (uniform random actions), `rse`, `gmc`.
    #[arg(long, value_delimiter = ',', default_value = "random")]
    pub planners: Vec<String>,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/dataset")]
    pub out: PathBuf,
}

/// Most seeds one shard takes (a map dataset records about 2.5 MB per episode).
const MAX_SHARD_SEEDS: u64 = 10_000_000;

/// The seeds of shard `index` of `count` over `total` seeds from `seed_start`, with checked arithmetic.
pub fn shard_seeds(seed_start: u64, total: u64, index: u64, count: u64) -> Result<SeedRange> {
    let all = SeedRange::new(seed_start, total)?;
    let shard = all
        .shard(index, count)?
        .with_context(|| format!("shard {index}/{count} of {total} seeds is empty"))?;
    if shard.count() > MAX_SHARD_SEEDS {
        bail!(
            "shard {index}/{count} has {} seeds, more than the {MAX_SHARD_SEEDS} one shard takes; use more shards",
            shard.count()
        );
    }
    Ok(shard)
}

fn parse_shard(text: &str) -> Result<(u64, u64)> {
    let (i, n) = text
        .split_once('/')
        .with_context(|| format!("--shard '{text}' is not i/n"))?;
    let (i, n): (u64, u64) = (
        i.trim()
            .parse()
            .with_context(|| format!("--shard '{text}': i is not a number"))?,
        n.trim()
            .parse()
            .with_context(|| format!("--shard '{text}': n is not a number"))?,
    );
    if n == 0 || i >= n {
        bail!("--shard {i}/{n}: need 0 <= i < n");
    }
    Ok((i, n))
}

/// A shard file being written: claimed by a lock beside it (a second run on the same shard fails at once),
/// written under a unique temporary name and moved into place only once complete.
struct ShardFile {
    path: PathBuf,
    file: AtomicFile,
    _claim: OutputLock,
}

/// Opens the shard file `OUT/{stem}-i-of-n.{ext}`.
fn create_shard(out: &Path, stem: &str, index: u64, count: u64, ext: &str) -> Result<ShardFile> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let path = out.join(format!("{stem}-{index:03}-of-{count:03}.{ext}"));
    let claim = OutputLock::beside(&path)?;
    let file = AtomicFile::create(&path)?;
    Ok(ShardFile {
        path,
        file,
        _claim: claim,
    })
}

/// Moves a complete shard into place and prints its summary (with the file, its size and the git revision).
fn finish_shard(shard: ShardFile, mut summary: serde_json::Value) -> Result<()> {
    let path = shard.path.clone();
    shard.file.commit()?;
    summary["file"] = json!(path.display().to_string());
    summary["bytes"] = json!(std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0));
    summary["git_rev"] = json!(GIT_REV);
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

/// Runs `vpush dataset ...`.
pub fn run(args: &DatasetArgs) -> Result<()> {
    match &args.command {
        DatasetCommand::Maps(maps) => run_maps(maps),
        DatasetCommand::Pushes(pushes) => run_pushes(pushes),
        DatasetCommand::Views(views) => views::run(views),
    }
}

fn run_pushes(args: &PushesArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let (index, count) = parse_shard(&args.shard)?;
    make_planner(&args.planner, &config.eval.gain)?;
    let range = shard_seeds(args.seed_start, args.scenes, index, count)?;
    let seeds = range.half_open();
    let source = json!({"planner": args.planner, "shard": [index, count], "scenes": args.scenes, "config": config});
    let header = PushDatasetHeader::new(config.push.push_map.clone(), seeds, source, GIT_REV);
    let mut shard = create_shard(&args.out, "pushes", index, count, "vppush")?;
    let mut writer = PushDatasetWriter::new(&mut shard.file, header)?;
    let t0 = std::time::Instant::now();
    let all: Vec<u64> = range.to_vec();
    let bar = progress_bar(
        all.len() as u64,
        "{elapsed_precise} [{bar:40}] {pos}/{len} scenes, eta {eta}",
    );
    let mut positive = 0usize;
    let mut sanity = PushSanity::default();
    let setup = config.setup()?;
    // Scenes in parallel, written in seed order, a batch at a time to bound memory.
    for batch in all.chunks(8) {
        let scenes = batch
            .par_iter()
            .map(|&seed| -> Result<Vec<PushSample>> {
                let scene = setup.sample_scene(seed)?;
                let mut env = ViewEnv::new(&setup);
                let mut planner = make_planner(&args.planner, &config.eval.gain)?;
                let samples = measure_scene_pushes(
                    &mut env,
                    &scene,
                    seed,
                    planner.as_mut(),
                    &config.push.pipeline,
                    &config.eval.gain,
                    &config.push.push_map,
                )
                .with_context(|| format!("measuring the pushes of scene {seed}"))?;
                bar.inc(1);
                Ok(samples)
            })
            .collect::<Result<Vec<_>>>()?;
        for sample in scenes.iter().flatten() {
            writer.write(sample)?;
            positive += usize::from(config.push.label.label(&sample.measurement));
            sanity.add_measurement(&sample.measurement);
        }
    }
    bar.finish_and_clear();
    let records = writer.finish()?;
    finish_shard(
        shard,
        json!({
            "seeds": seeds,
            "records": records,
            "positive_under_config_rule": positive,
            "positive_share": positive as f64 / records.max(1) as f64,
            "physics": sanity,
            "wall_s": t0.elapsed().as_secs_f64(),
        }),
    )
}

fn run_maps(args: &MapsArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let (index, count) = parse_shard(&args.shard)?;
    if args.planners.is_empty() || args.steps > u16::MAX as usize {
        bail!("need at least one planner and fewer than 65536 steps");
    }
    for name in args.planners.iter().filter(|n| n.as_str() != "random") {
        make_planner(name, &config.eval.gain)?;
    }
    let range = shard_seeds(args.seed_start, args.episodes, index, count)?;
    let seeds = range.half_open();
    let setup = config.setup()?;
    let termination = vpush_env::TerminationConfig {
        min_steps: usize::MAX,
        max_steps: args.steps.max(1),
        ..config.env.termination.clone()
    };
    let map_for_header = OccupancyHeightMap::new(config.map.clone())?;
    let source = json!({"planners": args.planners, "steps": args.steps, "shard": [index, count], "episodes": args.episodes, "config": config});
    let header = DatasetHeader::for_region(&map_for_header, seeds, source, GIT_REV);
    let mut shard = create_shard(&args.out, "maps", index, count, "vpmaps")?;
    let mut writer = DatasetWriter::new(&mut shard.file, header)?;
    let t0 = std::time::Instant::now();
    let all: Vec<u64> = range.to_vec();
    // Episodes in parallel, written in seed order, a batch at a time to bound memory.
    for batch in all.chunks(8) {
        let episodes = batch
            .par_iter()
            .map(|&seed| -> Result<Vec<MapSnapshot>> {
                let planner = &args.planners
                    [((seed - args.seed_start) % args.planners.len() as u64) as usize];
                record_episode(&config, &setup, &termination, seed, planner, args.steps)
            })
            .collect::<Result<Vec<_>>>()?;
        for snapshot in episodes.iter().flatten() {
            writer.write(snapshot)?;
        }
    }
    let records = writer.finish()?;
    finish_shard(
        shard,
        json!({
            "seeds": seeds,
            "records": records,
            "wall_s": t0.elapsed().as_secs_f64(),
        }),
    )
}

/// One episode of `steps` steps (uniformly random actions, or a planner's choices) and the map after 3P and
/// after every step.
fn record_episode(
    config: &VpushConfig,
    setup: &Setup,
    termination: &vpush_env::TerminationConfig,
    seed: u64,
    planner_name: &str,
    steps: usize,
) -> Result<Vec<MapSnapshot>> {
    let scene = setup.sample_scene(seed)?;
    let mut env = ViewEnv::new(setup).with_termination(termination.clone())?;
    env.reset(&scene, seed)?;
    let snapshot = |env: &ViewEnv, step: usize| -> Result<MapSnapshot> {
        let map = env.map().context("environment lost its map")?;
        Ok(MapSnapshot::of_region(map, seed, step as u16))
    };
    let mut out = vec![snapshot(&env, 0)?];
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0DA7_A5E7);
    let (mut planner, candidates) = if planner_name == "random" {
        (None, Vec::new())
    } else {
        let arm = setup.arm(&scene);
        let candidates = sample_candidates(
            config.eval.candidates,
            seed,
            env.action_space(),
            setup.camera(),
            &config.eval.gain,
            &arm,
        )?;
        let mut p = make_planner(planner_name, &config.eval.gain)?;
        p.reset(seed);
        (Some(p), candidates)
    };
    let mut visited = vec![false; candidates.len()];
    for step in 1..=steps {
        let action: [f32; 5] = match planner.as_mut() {
            None => std::array::from_fn(|_| rng.random_range(-1.0f32..=1.0)),
            Some(p) => {
                let planned = plan_next(&env, p.as_mut(), &candidates, &mut visited, step)?;
                env.action_space().to_action(&planned.pose)
            }
        };
        let result = env.step(&action)?;
        out.push(snapshot(&env, step)?);
        if result.terminated || result.truncated {
            break;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_seed_range_once() {
        let mut covered = Vec::new();
        for i in 0..7 {
            covered.extend(shard_seeds(100, 50, i, 7).expect("shard").iter());
        }
        assert_eq!(covered, (100..150).collect::<Vec<u64>>());
    }

    #[test]
    fn shard_ranges_that_pass_the_largest_seed_are_refused() {
        assert!(shard_seeds(u64::MAX, 2, 0, 1).is_err());
        assert!(shard_seeds(u64::MAX, 1, 0, 1).is_ok());
        assert!(
            shard_seeds(0, 2, 0, 5).is_err(),
            "an empty shard is an error"
        );
        assert!(parse_shard("3/2").is_err());
        assert!(parse_shard("1/0").is_err());
        assert_eq!(parse_shard("1/4").expect("valid"), (1, 4));
    }
}
