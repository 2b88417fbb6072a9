//! `vpush train vae`: the VAE map encoder on recorded maps, one checkpoint generation per epoch, the best
//! epoch's weights kept.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;
use vpush_learn::{
    load_map_inputs,
    map_input::{INPUT_COLS, INPUT_ROWS},
    validation_reconstructions, VaeConfig, VaeTrainer,
};

use crate::checkpoint::best_in_log;
use crate::input::dataset_files;
use crate::output::write_atomically;
use crate::ui::{progress_bar, say};
use crate::GIT_REV;

/// Arguments of `vpush train vae`.
#[derive(Debug, Args)]
pub struct VaeArgs {
    /// Dataset files (`*.vpmaps`) or directories holding them.
    #[arg(long, value_delimiter = ',', default_value = "out/dataset")]
    pub data: Vec<PathBuf>,
    /// Epochs in total (a resumed run continues up to this many).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Seed of the initial weights and the batch order.
    #[arg(long, default_value_t = 0)]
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
    let files = dataset_files(&args.data, "vpmaps")?;
    let t0 = std::time::Instant::now();
    let data = load_map_inputs(&files)?;
    eprintln!(
        "loaded {} maps from {} file(s) in {:.1} s",
        data.len(),
        files.len(),
        t0.elapsed().as_secs_f64()
    );
    let _claim = crate::output::claim_output(&args.out)?;
    let mut config = VaeConfig::default();
    if let Some(epochs) = args.epochs {
        config.epochs = epochs;
    }
    let checkpoint = args.out.join("checkpoint");
    let log_path = args.out.join("vae-log.csv");
    let best_path = args.out.join("vae.safetensors");
    let mut trainer = VaeTrainer::new(config.clone(), args.seed)?;
    let mut log =
        String::from("epoch,train_loss,train_bce,train_kl,val_loss,val_bce,val_kl,wall_s\n");
    if args.resume {
        log = crate::checkpoint::resume_epoch_trainer(
            &checkpoint,
            |path| Ok(trainer.load_checkpoint(path)?),
            &best_path,
            &log_path,
        )?;
        eprintln!("continuing at epoch {}", trainer.epoch());
    }
    // The best validation loss so far (the log rounds it, which is close enough for a resumed run).
    let mut best = best_val(&log);
    let bar = progress_bar(
        (config.epochs.saturating_sub(trainer.epoch())) as u64,
        "{elapsed_precise} [{bar:30}] epoch {pos}/{len} {msg}",
    );
    while trainer.epoch() < config.epochs {
        let epoch = trainer.epoch() + 1;
        let train = trainer.train_epoch(&data, &mut |done, total, loss| {
            bar.set_message(format!(
                "batch {done}/{total} loss {:.1} (bce {:.1}, kl {:.1})",
                loss.total, loss.bce, loss.kl
            ));
        })?;
        let val = trainer.validate(&data)?;
        let _ = writeln!(
            log,
            "{epoch},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.1}",
            train.total,
            train.bce,
            train.kl,
            val.total,
            val.bce,
            val.kl,
            t0.elapsed().as_secs_f64()
        );
        // The deployable weights are those of the best validation loss so far (later epochs may overfit).
        if val.total < best {
            best = val.total;
            trainer.vae().save(&best_path)?;
        }
        crate::checkpoint::write_epoch_generation(
            &checkpoint,
            epoch as u64,
            |path| Ok(trainer.save_checkpoint(path)?),
            &best_path,
            &log,
            &log_path,
        )?;
        say(
            &bar,
            format!(
            "epoch {epoch}: train {:.2} (bce {:.2} kl {:.2}), validation {:.2} (bce {:.2} kl {:.2})",
            train.total, train.bce, train.kl, val.total, val.bce, val.kl
        ),
        );
        bar.inc(1);
    }
    bar.finish_and_clear();
    let best_vae = vpush_learn::Vae::new(config.clone(), 0)?;
    best_vae.load_weights(&args.out.join("vae.safetensors"))?;
    let (inputs, outputs) = validation_reconstructions(&best_vae, &data, 8)?;
    vpush_plot::reconstruction_picture(&inputs, &outputs, INPUT_ROWS, INPUT_COLS)
        .save_png(&args.out.join("reconstructions.png"))?;
    let best_epoch = best_epoch(&log);
    let val = VaeTrainer::validation_loss(&best_vae, &data)?;
    let meta = json!({
        "model": "vae",
        "config": config,
        "seed": args.seed,
        "data": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "maps": data.len(),
        "validation": {"total": val.total, "bce": val.bce, "kl": val.kl},
        "epochs": trainer.epoch(),
        "best_epoch": best_epoch,
        "wall_s": t0.elapsed().as_secs_f64(),
        "git_rev": GIT_REV,
        "command": std::env::args().collect::<Vec<_>>().join(" "),
    });
    write_atomically(
        &args.out.join("vae.json"),
        &serde_json::to_string_pretty(&meta)?,
    )?;
    println!(
        "wrote {}: vae.safetensors, checkpoint/, vae-log.csv, reconstructions.png, vae.json",
        args.out.display()
    );
    Ok(())
}

/// (epoch, value of column `col`) of a training log's rows (CSV with the epoch first), in epoch order.

fn best_val(log: &str) -> f32 {
    best_in_log(log, 4, f32::INFINITY, |a, b| a < b).1
}

fn best_epoch(log: &str) -> usize {
    best_in_log(log, 4, f32::INFINITY, |a, b| a < b).0
}
