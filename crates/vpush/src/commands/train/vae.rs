//! `vpush train vae`: the VAE map encoder on recorded maps, one checkpoint generation per epoch, the best
//! epoch's weights kept.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use serde_json::json;
use vpush_learn::map_input::{INPUT_COLS, INPUT_ROWS};
use vpush_learn::{load_map_inputs, validation_reconstructions, MapInputs, VaeConfig, VaeTrainer};

use crate::checkpoint::{best_in_log, run_epochs, EpochFiles, EpochOutcome, EpochTraining};
use crate::input::dataset_files;
use crate::output::write_atomically;
use crate::GIT_REV;

/// Arguments of `vpush train vae`.
#[derive(Debug, Args)]
pub struct VaeArgs {
    /// Dataset files (`*.vpmaps`) or directories holding them.
    #[arg(long, value_delimiter = ',', default_value = "out/dataset")]
    pub data: Vec<PathBuf>,
    /// Epochs in total (a resumed run continues up to this many) [default: `vae.epochs` of the configuration,
    /// 20]
    #[arg(long)]
    pub epochs: Option<usize>,
    /// TOML configuration over the embedded defaults (its `[vae]` section).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed of the initial weights and the batch order.
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed: u64,
    /// Continue from the newest complete generation in `OUT/checkpoint/`.
    #[arg(long)]
    pub resume: bool,
    /// Output directory: `vae.safetensors`, `checkpoint/` (one generation per epoch), `vae-log.csv`, `reconstructions.png`,
    /// `vae.json`.
    #[arg(long, default_value = "out/vae")]
    pub out: PathBuf,
}

/// Runs `vpush train vae`.
pub fn run(args: &VaeArgs) -> Result<()> {
    let files_read = dataset_files(&args.data, "vpmaps")?;
    let t0 = std::time::Instant::now();
    let data = load_map_inputs(&files_read)?;
    eprintln!(
        "loaded {} maps from {} file(s) in {:.1} s",
        data.len(),
        files_read.len(),
        t0.elapsed().as_secs_f64()
    );
    let _claim = crate::output::claim_output(&args.out)?;
    let mut config = crate::config::VpushConfig::load(args.config.as_deref())?.vae;
    if let Some(epochs) = args.epochs {
        config.epochs = epochs;
    }
    let checkpoint = args.out.join("checkpoint");
    let log_path = args.out.join("vae-log.csv");
    let best_path = args.out.join("vae.safetensors");
    let mut run = VaeRun {
        trainer: VaeTrainer::new(config.clone(), args.seed)?,
        data: &data,
        started: t0,
    };
    let files = EpochFiles {
        checkpoint: &checkpoint,
        best_weights: &best_path,
        log_path: &log_path,
        log_header: "epoch,train_loss,train_bce,train_kl,val_loss,val_bce,val_kl,wall_s\n",
        score_column: 4,
        better: |a, b| a < b,
        worst: f32::INFINITY,
    };
    let log = run_epochs(&mut run, &files, config.epochs, args.resume)?;
    let model = TrainedVae {
        config: &config,
        epochs: run.trainer.epoch(),
        files: &files_read,
        log: &log,
        started: t0,
    };
    write_model_files(args, &model, &data)?;
    println!(
        "wrote {}: vae.safetensors, checkpoint/, vae-log.csv, reconstructions.png, vae.json",
        args.out.display()
    );
    Ok(())
}

/// The VAE through the shared epoch loop.
struct VaeRun<'a> {
    trainer: VaeTrainer,
    data: &'a MapInputs,
    started: std::time::Instant,
}

impl EpochTraining for VaeRun<'_> {
    fn epoch(&self) -> usize {
        self.trainer.epoch()
    }

    fn train_epoch(&mut self, bar: &indicatif::ProgressBar) -> Result<EpochOutcome> {
        let epoch = self.trainer.epoch() + 1;
        let train = self
            .trainer
            .train_epoch(self.data, &mut |done, total, loss| {
                bar.set_message(format!(
                    "batch {done}/{total} loss {:.1} (bce {:.1}, kl {:.1})",
                    loss.total, loss.bce, loss.kl
                ));
            })?;
        let val = self.trainer.validate(self.data)?;
        Ok(EpochOutcome {
            row: format!(
                "{epoch},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.1}",
                train.total,
                train.bce,
                train.kl,
                val.total,
                val.bce,
                val.kl,
                self.started.elapsed().as_secs_f64()
            ),
            score: val.total,
            line: format!(
                "train {:.2} (bce {:.2} kl {:.2}), validation {:.2} (bce {:.2} kl {:.2})",
                train.total, train.bce, train.kl, val.total, val.bce, val.kl
            ),
        })
    }

    fn save_weights(&self, path: &Path) -> Result<()> {
        Ok(self.trainer.vae().save(path)?)
    }

    fn save_state(&self, path: &Path) -> Result<()> {
        Ok(self.trainer.save_checkpoint(path)?)
    }

    fn load_state(&mut self, path: &Path) -> Result<()> {
        Ok(self.trainer.load_checkpoint(path)?)
    }
}

/// What `train vae` hands to [`write_model_files`].
struct TrainedVae<'a> {
    config: &'a VaeConfig,
    epochs: usize,
    files: &'a [PathBuf],
    log: &'a str,
    started: std::time::Instant,
}

/// The reconstruction picture and `vae.json` of the best epoch's weights.
fn write_model_files(args: &VaeArgs, model: &TrainedVae<'_>, data: &MapInputs) -> Result<()> {
    let best_vae = vpush_learn::Vae::new(model.config.clone(), 0)?;
    best_vae.load_weights(&args.out.join("vae.safetensors"))?;
    let (inputs, outputs) = validation_reconstructions(&best_vae, data, 8)?;
    vpush_plot::reconstruction_picture(&inputs, &outputs, INPUT_ROWS, INPUT_COLS)
        .save_png(&args.out.join("reconstructions.png"))?;
    let best_epoch = best_epoch(model.log);
    let val = VaeTrainer::validation_loss(&best_vae, data)?;
    let meta = json!({
        "model": "vae",
        "config": model.config,
        "seed": args.seed,
        "data": model.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "maps": data.len(),
        "validation": {"total": val.total, "bce": val.bce, "kl": val.kl},
        "epochs": model.epochs,
        "best_epoch": best_epoch,
        "wall_s": model.started.elapsed().as_secs_f64(),
        "git_rev": GIT_REV,
        "command": std::env::args().collect::<Vec<_>>().join(" "),
    });
    write_atomically(
        &args.out.join("vae.json"),
        &serde_json::to_string_pretty(&meta)?,
    )?;
    Ok(())
}

fn best_epoch(log: &str) -> usize {
    best_in_log(log, 4, f32::INFINITY, |a, b| a < b).0
}
