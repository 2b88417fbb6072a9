//! `vpush train views`: the view-gain predictor of the learned viewpoint planner on labels from `vpush dataset
//! views`; progress bar, CSV log, checkpoints, resume, and the best epoch (by the validation steps' share of the
//! oracle's one-step gain that greedy planning on the prediction keeps) as the deployable weights.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use vpush_learn::{
    load_view_gain_examples, validate_view_gain_net, ViewGainExamples, ViewGainManifest,
    ViewGainNet, ViewGainTrainer, VIEW_GAIN_MANIFEST_FILE, VIEW_GAIN_NET_FILE,
};

use crate::checkpoint::{
    best_in_log, run_epochs, write_epoch_curves, EpochFiles, EpochOutcome, EpochTraining,
};
use crate::config::VpushConfig;
use crate::input::dataset_files;
use crate::output::write_atomically;
use crate::GIT_REV;

/// Arguments of `vpush train views`.
#[derive(Debug, Args)]
pub struct ViewsArgs {
    /// View-gain files (`*.vpgains`) or directories holding them.
    #[arg(long, value_delimiter = ',', default_value = "out/view-gains")]
    pub data: Vec<PathBuf>,
    /// Epochs in total (a resumed run continues up to this many); default `views.net.epochs`.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Seed of the initial weights and the batch order.
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed: u64,
    /// TOML configuration over the embedded defaults (`[views.net]`; the camera and map the labels were made
    /// with).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue from the newest complete generation in `OUT/checkpoint/`.
    #[arg(long)]
    pub resume: bool,
    /// Output directory: `view-gain.safetensors`, `view-gain.json`, `checkpoint/`, `view-gain-log.csv`,
    /// `curves.png`.
    #[arg(long, default_value = "out/learned")]
    pub out: PathBuf,
}

const LOG_HEADER: &str = "epoch,train_loss,val_loss,val_spearman,val_chosen_share,wall_s\n";
/// The column of the score that picks the shipped epoch.
const SCORE_COLUMN: usize = 4;

/// Runs `vpush train views`.
pub fn run(args: &ViewsArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let mut net_config = config.views.net.clone();
    if let Some(epochs) = args.epochs {
        net_config.epochs = epochs;
    }
    let files = dataset_files(&args.data, "vpgains")?;
    let t0 = std::time::Instant::now();
    let data = load_view_gain_examples(&files, &config.camera, &config.map)?;
    eprintln!(
        "loaded {} steps ({} labelled candidates) from {} file(s) in {:.1} s",
        data.len(),
        data.candidates(),
        files.len(),
        t0.elapsed().as_secs_f64()
    );
    let _claim = crate::output::claim_output(&args.out)?;
    let checkpoint = args.out.join("checkpoint");
    let log_path = args.out.join("view-gain-log.csv");
    let best_path = args.out.join(VIEW_GAIN_NET_FILE);
    let mut run = ViewsRun {
        trainer: ViewGainTrainer::new(net_config.clone(), args.seed)?,
        data: &data,
        started: t0,
    };
    let epoch_files =
        EpochFiles::maximising(&checkpoint, &best_path, &log_path, LOG_HEADER, SCORE_COLUMN);
    let log = run_epochs(&mut run, &epoch_files, net_config.epochs, args.resume)?;
    write_epoch_curves(
        &log,
        &args.out.join("curves.png"),
        &[
            (1, "training loss"),
            (2, "validation loss"),
            (3, "validation Spearman of predicted and true gains"),
            (
                SCORE_COLUMN,
                "validation share of the best gain greedy planning keeps",
            ),
        ],
    )?;
    let best_net = ViewGainNet::new(net_config.clone(), 0)?;
    best_net
        .load_weights(&best_path)
        .context("no epoch finished; nothing to ship")?;
    let validation = validate_view_gain_net(&best_net, &data, false)?;
    let blind = validate_view_gain_net(&best_net, &data, true)?;
    let manifest = ViewGainManifest {
        net: net_config,
        validation: validation.clone(),
        provenance: json!({
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "seed": args.seed,
            "data": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "steps": data.len(),
            "candidates": data.candidates(),
            "epochs": run.trainer.epoch(),
            "best_epoch": best_in_log(&log, SCORE_COLUMN, f32::NEG_INFINITY, |a, b| a > b).0,
            "validation_with_the_map_zeroed": blind,
            "wall_s": t0.elapsed().as_secs_f64(),
            "git_rev": GIT_REV,
        }),
    };
    write_atomically(
        &args.out.join(VIEW_GAIN_MANIFEST_FILE),
        &serde_json::to_string_pretty(&manifest)?,
    )?;
    println!(
        "validation ({} steps): Spearman {:.3}, greedy keeps {:.3} of the best gain, loss {:.4}; with the map zeroed: Spearman {:.3}, keeps {:.3}",
        validation.steps,
        validation.spearman,
        validation.chosen_share,
        validation.loss,
        blind.spearman,
        blind.chosen_share
    );
    println!(
        "wrote {}: {VIEW_GAIN_NET_FILE}, {VIEW_GAIN_MANIFEST_FILE}, checkpoint/, view-gain-log.csv, curves.png",
        args.out.display()
    );
    Ok(())
}

/// The view-gain network through the shared epoch loop.
struct ViewsRun<'a> {
    trainer: ViewGainTrainer,
    data: &'a ViewGainExamples,
    started: std::time::Instant,
}

impl EpochTraining for ViewsRun<'_> {
    fn epoch(&self) -> usize {
        self.trainer.epoch()
    }

    fn train_epoch(&mut self, bar: &indicatif::ProgressBar) -> Result<EpochOutcome> {
        let epoch = self.trainer.epoch() + 1;
        let train_loss = self
            .trainer
            .train_epoch(self.data, &mut |done, total, loss| {
                bar.set_message(format!("batch {done}/{total} loss {loss:.4}"));
            })?;
        let val = validate_view_gain_net(self.trainer.net(), self.data, false)?;
        Ok(EpochOutcome {
            row: format!(
                "{epoch},{train_loss:.5},{:.5},{:.5},{:.5},{:.1}",
                val.loss,
                val.spearman,
                val.chosen_share,
                self.started.elapsed().as_secs_f64()
            ),
            score: val.chosen_share,
            line: format!(
                "train loss {train_loss:.4}, validation loss {:.4}, Spearman {:.3}, greedy keeps {:.3}",
                val.loss, val.spearman, val.chosen_share
            ),
        })
    }

    fn save_weights(&self, path: &Path) -> Result<()> {
        Ok(self.trainer.net().save(path)?)
    }

    fn save_state(&self, path: &Path) -> Result<()> {
        Ok(self.trainer.save_checkpoint(path)?)
    }

    fn load_state(&mut self, path: &Path) -> Result<()> {
        Ok(self.trainer.load_checkpoint(path)?)
    }
}
