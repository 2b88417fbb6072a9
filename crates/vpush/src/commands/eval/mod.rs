//! `vpush eval views` and `vpush eval push`: the paired comparisons of the paper's Table I (viewpoint planners)
//! and Table II (push scorers after a viewpoint planner), as JSON, Markdown and a chart.

pub mod push;
pub mod views;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use indicatif::ProgressBar;
use vpush_core::SeedRange;
use vpush_env::Setup;
use vpush_eval::{EvalError, Harness};

use crate::config::VpushConfig;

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
}

/// Which scenes, which configuration, where the results go: what both evaluations share.
#[derive(Debug, Args)]
pub struct EvalScenes {
    /// Number of scenes.
    #[arg(long, default_value_t = 100)]
    pub scenes: u64,
    /// Seed of the first scene; scene i has seed `seed_start + i`.
    #[arg(long, default_value_t = 1_000_000)]
    pub seed_start: u64,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The learned viewpoint planner's model directory (`learned.json`, `actor.safetensors`,
    /// `vae.safetensors`), for the planners named `learned` and `learned-blind`.
    #[arg(long, default_value = "models/learned")]
    pub model: PathBuf,
}

impl EvalScenes {
    /// The seeds of the scenes, checked.
    pub fn seeds(&self) -> Result<Vec<u64>> {
        Ok(SeedRange::bounded(self.seed_start, self.scenes, MAX_EVAL_SCENES, "scenes")?.to_vec())
    }

    /// The configuration.
    pub fn config(&self) -> Result<VpushConfig> {
        VpushConfig::load(self.config.as_deref())
    }
}

/// Runs `vpush eval ...`.
pub fn run(args: &EvalArgs) -> Result<()> {
    match &args.command {
        EvalCommand::Views(views) => views::run(views),
        EvalCommand::Push(push) => push::run(push),
    }
}

/// Runs `evaluate` on a harness whose scenes the setup samples, with a progress bar over the scenes.
pub fn with_harness<T>(
    setup: &Setup,
    scenes: u64,
    evaluate: impl FnOnce(&Harness<'_>) -> Result<T, EvalError>,
) -> Result<T> {
    let bar: ProgressBar = crate::ui::progress_bar(
        scenes,
        "{elapsed_precise} [{bar:40}] {pos}/{len} scenes, eta {eta}",
    );
    let scene_for = |seed: u64| -> Result<_, EvalError> { Ok(setup.sample_scene(seed)?) };
    let on_scene_done = || bar.inc(1);
    let harness = Harness {
        setup,
        scene_for: &scene_for,
        on_scene_done: &on_scene_done,
    };
    let result = evaluate(&harness);
    bar.finish_and_clear();
    Ok(result?)
}
