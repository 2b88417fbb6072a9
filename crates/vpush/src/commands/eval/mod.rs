//! `vpush eval views` and `vpush eval push`: the paired comparisons of the paper's Table I (viewpoint planners)
//! and Table II (push scorers after a viewpoint planner), as JSON, Markdown and a chart.

pub mod push;
pub mod shard;
pub mod views;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use indicatif::ProgressBar;
use vpush_core::SeedRange;
use vpush_env::Setup;
use vpush_eval::{EpisodeSink, EvalError, Harness, PairComparison, RecordedEpisode};

use crate::commands::map_files::write_episode;

use crate::config::VpushConfig;
use shard::Shard;

/// Most scenes one evaluation takes: every episode of every method is kept in memory and in the JSON.
pub const MAX_EVAL_SCENES: u64 = 1_000_000;

/// `vpush eval ...`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(subcommand)]
    command: EvalCommand,
}

#[derive(Debug, Subcommand)]
enum EvalCommand {
    /// Compare viewpoint planners on the same scenes: entropy reduction, views, planning time, t-tests.
    Views(views::ViewsArgs),
    /// Compare push scorers on the same scenes after the same viewpoint planner, at one or more push lengths.
    Push(push::PushArgs),
    /// Join the shard files of one evaluation (`--shard i/n`) into the files an unsharded run writes.
    Merge(MergeArgs),
}

/// Arguments of `vpush eval merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard files, or directories holding them (`shard-*.json`).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
}

/// A run of held-out scenes and the configuration: what every command over many scenes takes (both
/// evaluations, `vpush grasp`).
#[derive(Debug, Args)]
pub struct SceneRun {
    /// Number of scenes.
    #[arg(long, default_value_t = 100)]
    pub scenes: u64,
    /// Seed of the first scene; scene i has seed `seed_start + i`.
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 1_000_000)]
    pub seed_start: u64,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl SceneRun {
    /// All the run's seeds, checked.
    pub fn seed_range(&self) -> Result<SeedRange> {
        Ok(SeedRange::bounded(
            self.seed_start,
            self.scenes,
            MAX_EVAL_SCENES,
            "scenes",
        )?)
    }

    /// The configuration.
    pub fn config(&self) -> Result<VpushConfig> {
        VpushConfig::load(self.config.as_deref())
    }
}

/// Which scenes, which configuration, which models, which shard: what both evaluations share.
#[derive(Debug, Args)]
pub struct EvalScenes {
    #[command(flatten)]
    pub run: SceneRun,
    /// The learned viewpoint planner's model directory (`view-gain.json`, `view-gain.safetensors`), for the
    /// planners named `learned` and `learned-blind` [default: the shipped model, embedded in vpush]
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The paper's agent (`learned.json`, `actor.safetensors`, `vae.safetensors`), for the planners named
    /// `paper` and `paper-blind` [default: the shipped model, embedded in vpush]
    #[arg(long)]
    pub paper_model: Option<PathBuf>,
    /// Run only shard i of n (from 0): the i-th of n contiguous slices of the scenes, written as
    /// `shard-i-of-n.json` into the output directory for `vpush eval merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Record every episode into this directory as `<method>-<seed>.mcap` (rosbag2's MCAP: each view's TF,
    /// camera info and depth image, the map after it, each push as an arrow), to replay in Foxglove or RViz
    /// or map again with `vpush map --bag`. Every image is kept until its episode ends.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
}

impl EvalScenes {
    /// Where the learned planners' models are: the flags' directories, or the shipped models.
    pub fn model_dirs(&self) -> crate::models::ModelDirs<'_> {
        crate::models::ModelDirs {
            learned: self.model.as_deref(),
            paper: self.paper_model.as_deref(),
        }
    }

    /// All the evaluation's seeds, checked.
    pub fn seed_range(&self) -> Result<SeedRange> {
        self.run.seed_range()
    }

    /// The seeds this run takes: all, or its shard's.
    pub fn seeds(&self) -> Result<Vec<u64>> {
        let all = self.seed_range()?;
        match self.shard {
            Some(shard) => shard.seeds(&all),
            None => Ok(all.to_vec()),
        }
    }

    /// The configuration.
    pub fn config(&self) -> Result<VpushConfig> {
        self.run.config()
    }
}

/// Runs `vpush eval ...`.
pub fn run(args: &EvalArgs) -> Result<()> {
    match &args.command {
        EvalCommand::Views(views) => views::run(views),
        EvalCommand::Push(push) => push::run(push),
        EvalCommand::Merge(merge) => {
            let paths = shard::shard_paths(&merge.shards)?;
            let first = paths.first().context("no shard files to merge")?;
            match shard::shard_kind(first)?.as_str() {
                "views" => views::merge(&paths, &merge.out),
                "push" => push::merge(&paths, &merge.out),
                other => anyhow::bail!("{}: unknown shard kind '{other}'", first.display()),
            }
        }
    }
}

/// Runs `evaluate` on a harness whose scenes the setup samples, with a progress bar over the scenes; with
/// `record`, every episode is written there as an MCAP recording.
pub fn with_harness<T>(
    setup: &Setup,
    config: &VpushConfig,
    scenes: usize,
    record: Option<&Path>,
    evaluate: impl FnOnce(&Harness<'_>) -> Result<T, EvalError>,
) -> Result<T> {
    if let Some(dir) = record {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--record {}: cannot create the directory", dir.display()))?;
    }
    let bar: ProgressBar = crate::ui::progress_bar(
        scenes as u64,
        "{elapsed_precise} [{bar:40}] {pos}/{len} scenes, eta {eta}",
    );
    let scene_for = |seed: u64| -> Result<_, EvalError> { Ok(setup.sample_scene(seed)?) };
    let on_scene_done = || bar.inc(1);
    let sink = record.map(|dir| {
        move |episode: RecordedEpisode<'_>| -> Result<(), EvalError> {
            let path = dir.join(format!("{}-{}.mcap", episode.method, episode.seed));
            write_episode(&path, config, setup, &episode).map_err(|e| EvalError::Record {
                method: episode.method.clone(),
                seed: episode.seed,
                why: format!("{e:#}"),
            })
        }
    });
    let harness = Harness {
        setup,
        scene_for: &scene_for,
        on_scene_done: &on_scene_done,
        record: sink.as_ref().map(|s| s as &EpisodeSink<'_>),
    };
    let result = evaluate(&harness);
    bar.finish_and_clear();
    Ok(result?)
}

/// A table of paired t-tests, one row per pair, under a heading saying what was tested.
pub fn write_t_tests(s: &mut String, title: &str, tests: &[PairComparison]) {
    use std::fmt::Write as _;
    if tests.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nPaired t-tests on {title}:\n\n| a | b | mean a - b | t | p |\n|---|---|---|---|---|"
    );
    for pair in tests {
        match &pair.test {
            Some(t) => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:+.3} | {:.2} | {:.2e} |",
                    pair.a, pair.b, t.mean_difference, t.t, t.p_value
                );
            }
            None => {
                let _ = writeln!(s, "| {} | {} | – | – | – |", pair.a, pair.b);
            }
        }
    }
}
