//! `vpush train push`: the push network on pushes measured by `vpush dataset pushes`, labelled by the
//! configuration's label rule; progress bar, CSV log, checkpoints, resume, and the best epoch (by validation
//! ROC AUC: the scorer ranks proposals, so ranking is what counts) as the deployable weights.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use vpush_learn::{
    load_push_examples, validate_push_net, PushExamples, PushManifest, PushNet, PushTrainer,
    PushValidation, PUSH_MANIFEST_FILE, PUSH_NET_FILE,
};

use crate::checkpoint::{best_in_log, run_epochs, EpochFiles, EpochOutcome, EpochTraining};
use crate::config::VpushConfig;
use crate::input::dataset_files;
use crate::output::write_atomically;
use crate::GIT_REV;

/// Arguments of `vpush train push`.
#[derive(Debug, Args)]
pub struct PushArgs {
    /// Push dataset files (`*.vppush`) or directories holding them.
    #[arg(long, value_delimiter = ',', default_value = "out/pushes")]
    pub data: Vec<PathBuf>,
    /// Epochs in total (a resumed run continues up to this many); default `push.net.epochs`.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Seed of the initial weights, the batch order and the mirroring.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// TOML configuration over the embedded defaults (`[push.net]`, `[push.label]`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue from the newest complete generation in `OUT/checkpoint/`.
    #[arg(long)]
    pub resume: bool,
    /// Output directory: `push.safetensors`, `push.json`, `checkpoint/` (one generation per epoch), `push-log.csv`.
    #[arg(long, default_value = "out/push")]
    pub out: PathBuf,
}

const LOG_HEADER: &str = "epoch,train_loss,val_loss,val_accuracy,val_roc_auc,wall_s\n";

/// Runs `vpush train push`.
pub fn run(args: &PushArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let mut net_config = config.push.net.clone();
    if let Some(epochs) = args.epochs {
        net_config.epochs = epochs;
    }
    let files = dataset_files(&args.data, "vppush")?;
    let t0 = std::time::Instant::now();
    let data = load_push_examples(&files, &config.push.label)?;
    let positives = data.labels.iter().filter(|&&l| l != 0).count();
    eprintln!(
        "loaded {} pushes ({positives} good under the label rule) from {} file(s) in {:.1} s",
        data.len(),
        files.len(),
        t0.elapsed().as_secs_f64()
    );
    let _claim = crate::output::claim_output(&args.out)?;
    let checkpoint = args.out.join("checkpoint");
    let log_path = args.out.join("push-log.csv");
    let best_path = args.out.join(PUSH_NET_FILE);
    let mut run = PushRun {
        trainer: PushTrainer::new(net_config.clone(), data.size, args.seed)?,
        data: &data,
        started: t0,
    };
    let epoch_files = EpochFiles {
        checkpoint: &checkpoint,
        best_weights: &best_path,
        log_path: &log_path,
        log_header: LOG_HEADER,
        score_column: 4,
        better: |a, b| a > b,
        worst: f32::NEG_INFINITY,
    };
    let log = run_epochs(&mut run, &epoch_files, net_config.epochs, args.resume)?;
    let best_net = PushNet::new(net_config.clone(), data.size, 0)?;
    best_net
        .load_weights(&args.out.join(PUSH_NET_FILE))
        .context("no epoch finished; nothing to ship")?;
    let validation: PushValidation = validate_push_net(&best_net, &data)?;
    let manifest = PushManifest {
        net: net_config,
        push_map: data.push_map.clone(),
        label: config.push.label.clone(),
        validation: validation.clone(),
        provenance: json!({
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "seed": args.seed,
            "data": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "pushes": data.len(),
            "good_pushes": positives,
            "epochs": run.trainer.epoch(),
            "best_epoch": best_auc(&log).0,
            "wall_s": t0.elapsed().as_secs_f64(),
            "git_rev": GIT_REV,
        }),
    };
    write_atomically(
        &args.out.join(PUSH_MANIFEST_FILE),
        &serde_json::to_string_pretty(&manifest)?,
    )?;
    println!(
        "validation ({} pushes, {} good): accuracy {:.3}, ROC AUC {:.3}, loss {:.4}",
        validation.count,
        validation.positives,
        validation.accuracy,
        validation.roc_auc,
        validation.loss
    );
    println!(
        "wrote {}: {PUSH_NET_FILE}, {PUSH_MANIFEST_FILE}, checkpoint/, push-log.csv",
        args.out.display()
    );
    Ok(())
}

/// The push network through the shared epoch loop.
struct PushRun<'a> {
    trainer: PushTrainer,
    data: &'a PushExamples,
    started: std::time::Instant,
}

impl EpochTraining for PushRun<'_> {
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
        let val = self.trainer.validate(self.data)?;
        Ok(EpochOutcome {
            row: format!(
                "{epoch},{train_loss:.5},{:.5},{:.5},{:.5},{:.1}",
                val.loss,
                val.accuracy,
                val.roc_auc,
                self.started.elapsed().as_secs_f64()
            ),
            score: val.roc_auc,
            line: format!(
                "train loss {train_loss:.4}, validation loss {:.4}, accuracy {:.3}, ROC AUC {:.3}",
                val.loss, val.accuracy, val.roc_auc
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

/// The epoch and value of the best validation ROC AUC (column 4) so far; minus infinity before the first epoch.
fn best_auc(log: &str) -> (usize, f32) {
    best_in_log(log, 4, f32::NEG_INFINITY, |a, b| a > b)
}
