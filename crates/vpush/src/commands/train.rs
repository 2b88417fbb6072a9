//! `vpush train ...`: the VAE map encoder, the TQC agent and the push network, with progress bars, logs,
//! checkpoints and resume.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use vpush_learn::{load_map_inputs, reconstruction_png, VaeConfig, VaeTrainer};

use crate::output::write_atomically;
use crate::GIT_REV;

/// `vpush train ...`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    #[command(subcommand)]
    command: TrainCommand,
}

#[derive(Debug, Subcommand)]
enum TrainCommand {
    /// Train the VAE map encoder on maps recorded by `vpush dataset maps`.
    Vae(VaeArgs),
    /// Train the TQC viewpoint agent against the environment.
    Agent(crate::commands::train_agent::AgentArgs),
    /// Train the push network on pushes measured by `vpush dataset pushes`.
    Push(crate::commands::train_push::PushArgs),
}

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

/// Runs `vpush train ...`.
pub fn run(args: &TrainArgs) -> Result<()> {
    match &args.command {
        TrainCommand::Vae(vae) => run_vae(vae),
        TrainCommand::Agent(agent) => crate::commands::train_agent::run(agent),
        TrainCommand::Push(push) => crate::commands::train_push::run(push),
    }
}

/// Expands directories into their files with extension `ext` (`vpmaps`, `vppush`), sorted.
pub fn dataset_files(inputs: &[PathBuf], ext: &str) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .with_context(|| format!("cannot read {}", input.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == ext))
                .collect();
            found.sort();
            files.extend(found);
        } else if input.exists() {
            files.push(input.clone());
        } else {
            bail!("{} does not exist", input.display());
        }
    }
    if files.is_empty() {
        bail!("no .{ext} files in {inputs:?}; record some with `vpush dataset`");
    }
    Ok(files)
}

/// Prints a line above the bar, or to stderr when the bar is hidden (not a terminal: a log file).
pub fn say(bar: &ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// A progress bar with the house style.
pub fn progress_bar(len: u64, template: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

fn run_vae(args: &VaeArgs) -> Result<()> {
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
    reconstruction_png(&best_vae, &data, 8, &args.out.join("reconstructions.png"))?;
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
fn log_column(log: &str, col: usize) -> Vec<(usize, f32)> {
    log.lines()
        .skip(1)
        .filter_map(|l| {
            let cols: Vec<&str> = l.split(',').collect();
            Some((cols.first()?.parse().ok()?, cols.get(col)?.parse().ok()?))
        })
        .collect()
}

/// The epoch and value of the best row of column `col` (`better(a, b)`: a beats b), or `(0, start)` when the
/// log has no rows.
pub fn best_in_log(
    log: &str,
    col: usize,
    start: f32,
    better: fn(f32, f32) -> bool,
) -> (usize, f32) {
    let mut best = (0, start);
    for (epoch, value) in log_column(log, col) {
        if better(value, best.1) {
            best = (epoch, value);
        }
    }
    best
}

fn best_val(log: &str) -> f32 {
    best_in_log(log, 4, f32::INFINITY, |a, b| a < b).1
}

fn best_epoch(log: &str) -> usize {
    best_in_log(log, 4, f32::INFINITY, |a, b| a < b).0
}

/// Loads the VAE written by `vpush train vae` (its `vae.json` gives the configuration).
pub fn load_vae(dir: &Path) -> Result<vpush_learn::Vae> {
    let meta_path = dir.join("vae.json");
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&meta_path)
            .with_context(|| format!("cannot read {}", meta_path.display()))?,
    )
    .with_context(|| format!("{} is not JSON", meta_path.display()))?;
    let config: VaeConfig = serde_json::from_value(meta["config"].clone())
        .with_context(|| format!("{}: no valid 'config'", meta_path.display()))?;
    let vae = vpush_learn::Vae::new(config, 0)?;
    vae.load_weights(&dir.join("vae.safetensors"))?;
    Ok(vae)
}
