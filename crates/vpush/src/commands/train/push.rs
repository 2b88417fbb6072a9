//! `vpush train push`: the push network on pushes measured by `vpush dataset pushes`, labelled by the
//! configuration's label rule and valued by its utility; progress bar, CSV log, checkpoints, resume, and the
//! best epoch as the deployable weights: by the utility of the push it would choose in each validation scene
//! for the utility objective, by validation ROC AUC for the label (the scorer ranks proposals, so ranking is
//! what counts).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use vpush_learn::{
    load_push_examples, validate_push_net, PushExamples, PushManifest, PushNet, PushObjective,
    PushTrainer, PushValidation, PUSH_MANIFEST_FILE, PUSH_NET_FILE,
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
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed: u64,
    /// TOML configuration over the embedded defaults (`[push.net]`, `[push.label]`, `[push.utility]`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue from the newest complete generation in `OUT/checkpoint/`.
    #[arg(long)]
    pub resume: bool,
    /// Output directory: `push.safetensors`, `push.json`, `checkpoint/` (one generation per epoch), `push-log.csv`.
    #[arg(long, default_value = "out/push")]
    pub out: PathBuf,
}

const LOG_HEADER: &str = "epoch,train_loss,val_loss,val_accuracy,val_roc_auc,val_chosen_utility,val_chosen_gain,val_chosen_displacement_m,wall_s\n";

/// The log's column of the model-selection score of an objective.
fn score_column(objective: PushObjective) -> usize {
    match objective {
        PushObjective::Label => 4,
        PushObjective::Utility => 5,
    }
}

/// Runs `vpush train push`.
pub fn run(args: &PushArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let mut net_config = config.push.net.clone();
    if let Some(epochs) = args.epochs {
        net_config.epochs = epochs;
    }
    let files = dataset_files(&args.data, "vppush")?;
    let t0 = std::time::Instant::now();
    let data = load_push_examples(&files, &config.push.label, &config.push.utility)?;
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
    let epoch_files = EpochFiles::maximising(
        &checkpoint,
        &best_path,
        &log_path,
        LOG_HEADER,
        score_column(net_config.objective),
    );
    let log = run_epochs(&mut run, &epoch_files, net_config.epochs, args.resume)?;
    let best_net = PushNet::new(net_config.clone(), data.size, 0)?;
    best_net
        .load_weights(&args.out.join(PUSH_NET_FILE))
        .context("no epoch finished; nothing to ship")?;
    let validation: PushValidation = validate_push_net(&best_net, &data)?;
    let best_epoch = best_in_log(
        &log,
        score_column(net_config.objective),
        f32::NEG_INFINITY,
        |a, b| a > b,
    )
    .0;
    let manifest = PushManifest {
        net: net_config,
        push_map: data.push_map.clone(),
        label: config.push.label.clone(),
        utility: config.push.utility.clone(),
        validation: validation.clone(),
        provenance: json!({
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "seed": args.seed,
            "data": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "pushes": data.len(),
            "good_pushes": positives,
            "epochs": run.trainer.epoch(),
            "best_epoch": best_epoch,
            "wall_s": t0.elapsed().as_secs_f64(),
            "git_rev": GIT_REV,
        }),
    };
    write_atomically(
        &args.out.join(PUSH_MANIFEST_FILE),
        &serde_json::to_string_pretty(&manifest)?,
    )?;
    let choice = &validation.choice;
    println!(
        "validation ({} pushes, {} good): accuracy {:.3}, ROC AUC {:.3}, loss {:.4}; in {} scenes the chosen push \
         uncovers {:.4} (random {:.4}, best by utility {:.4}) and moves {:.3} m (random {:.3} m)",
        validation.count,
        validation.positives,
        validation.accuracy,
        validation.roc_auc,
        validation.loss,
        choice.scenes,
        choice.chosen_gain,
        choice.random_gain,
        choice.best_gain,
        choice.chosen_displacement_m,
        choice.random_displacement_m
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
        let choice = &val.choice;
        Ok(EpochOutcome {
            row: format!(
                "{epoch},{train_loss:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.1}",
                val.loss,
                val.accuracy,
                val.roc_auc,
                choice.chosen_utility,
                choice.chosen_gain,
                choice.chosen_displacement_m,
                self.started.elapsed().as_secs_f64()
            ),
            score: match self.trainer.net().config().objective {
                PushObjective::Label => val.roc_auc,
                PushObjective::Utility => choice.chosen_utility,
            },
            line: format!(
                "train loss {train_loss:.4}, validation loss {:.4}, ROC AUC {:.3}, chosen push: utility {:.3} \
                 (random {:.3}), gain {:.4} (random {:.4}), displacement {:.3} m (random {:.3} m)",
                val.loss,
                val.roc_auc,
                choice.chosen_utility,
                choice.random_utility,
                choice.chosen_gain,
                choice.random_gain,
                choice.chosen_displacement_m,
                choice.random_displacement_m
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
