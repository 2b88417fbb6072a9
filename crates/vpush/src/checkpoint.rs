//! Checkpoint generations as the training commands use them (`vpush_core::generation` underneath): resume
//! from the newest complete one, and the per-epoch generation of the VAE and push trainers.

use std::path::Path;

use anyhow::{bail, Context, Result};
use vpush_core::generation::{self, Generation, GenerationWriter};

use crate::output::write_atomically;

/// The newest complete generation under `root`, after printing which newer ones were skipped and why; an
/// error when there is none.
pub fn resume_from(root: &Path) -> Result<Generation> {
    let (latest, skipped) = generation::latest_complete(root)?;
    for note in &skipped {
        eprintln!("skipping checkpoint generation {note}");
    }
    match latest {
        Some(generation) => Ok(generation),
        None => bail!(
            "no complete checkpoint generation in {}{}; start without --resume",
            root.display(),
            if skipped.is_empty() {
                ""
            } else {
                " (see the skipped ones above)"
            }
        ),
    }
}

/// Inside an epoch trainer's generation: the trainer's state, the log so far, and the best weights so far.
pub const TRAINER_STATE: &str = "trainer.safetensors";
/// The log file inside a generation (every trainer's).
pub const LOG: &str = "log.csv";
/// The best weights inside a generation.
pub const BEST: &str = "best.safetensors";

/// Writes the generation of `epoch`: the trainer's state (`save_state` writes the path it is given), the log,
/// and the best weights (from `best_weights`, the deployable file beside the checkpoint). Then the deployable
/// file and the log beside it are brought up to date from the generation, so all three always agree.
pub fn write_epoch_generation(
    root: &Path,
    epoch: u64,
    save_state: impl FnOnce(&Path) -> Result<()>,
    best_weights: &Path,
    log_text: &str,
    log_path: &Path,
) -> Result<()> {
    let generation = GenerationWriter::begin(root, epoch)?;
    save_state(&generation.dir().join(TRAINER_STATE))?;
    if best_weights.exists() {
        std::fs::copy(best_weights, generation.dir().join(BEST))
            .with_context(|| format!("cannot copy {}", best_weights.display()))?;
    }
    write_atomically(&generation.dir().join(LOG), log_text)?;
    generation.commit()?;
    write_atomically(log_path, log_text)
}

/// Resumes an epoch trainer from the newest complete generation under `root`: `load_state` reads the trainer's
/// state from the path it is given, the deployable best weights and the log beside the checkpoint are restored
/// from the generation, and the log is returned to continue.
pub fn resume_epoch_trainer(
    root: &Path,
    load_state: impl FnOnce(&Path) -> Result<()>,
    best_weights: &Path,
    log_path: &Path,
) -> Result<String> {
    let generation = resume_from(root)?;
    load_state(&generation.dir.join(TRAINER_STATE))?;
    let best = generation.dir.join(BEST);
    if best.exists() {
        let bytes =
            std::fs::read(&best).with_context(|| format!("cannot read {}", best.display()))?;
        vpush_core::write_atomically(best_weights, &bytes)?;
    }
    let log = std::fs::read_to_string(generation.dir.join(LOG))
        .with_context(|| format!("{}: no log", generation.dir.display()))?;
    write_atomically(log_path, &log)?;
    eprintln!("resumed from {}", generation.dir.display());
    Ok(log)
}

/// The `(epoch, value)` pairs of column `col` of a training log (header skipped, unparsable rows left out).
pub fn log_column(log: &str, col: usize) -> Vec<(usize, f32)> {
    log.lines()
        .skip(1)
        .filter_map(|l| {
            let cols: Vec<&str> = l.split(',').collect();
            Some((cols.first()?.parse().ok()?, cols.get(col)?.parse().ok()?))
        })
        .collect()
}

/// Learning curves of an epoch log: one panel per `(column, title)`, against the epoch.
pub fn write_epoch_curves(log: &str, path: &Path, panels: &[(usize, &str)]) -> Result<()> {
    let curves: Vec<vpush_plot::Curve<'_>> = panels
        .iter()
        .map(|&(col, title)| vpush_plot::Curve {
            title,
            points: log_column(log, col)
                .into_iter()
                .map(|(epoch, v)| (epoch as f64, f64::from(v)))
                .collect(),
        })
        .collect();
    vpush_plot::curves_chart(path, "epoch", &curves)?;
    Ok(())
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

/// One epoch as the shared epoch loop logs and compares it.
pub struct EpochOutcome {
    /// The log row (without the newline).
    pub row: String,
    /// The validation score the best weights are chosen by.
    pub score: f32,
    /// The line shown to the person at the terminal.
    pub line: String,
}

/// A model trained epoch by epoch (the VAE, the push network): what [`run_epochs`] needs of it.
pub trait EpochTraining {
    /// Epochs finished so far.
    fn epoch(&self) -> usize;
    /// Trains one epoch (reporting progress on `bar`) and validates it.
    fn train_epoch(&mut self, bar: &indicatif::ProgressBar) -> Result<EpochOutcome>;
    /// Writes the current weights, the deployable file.
    fn save_weights(&self, path: &Path) -> Result<()>;
    /// Writes the trainer's whole state.
    fn save_state(&self, path: &Path) -> Result<()>;
    /// Reads the trainer's whole state.
    fn load_state(&mut self, path: &Path) -> Result<()>;
}

/// Where an epoch trainer's files go, and how its scores compare.
pub struct EpochFiles<'a> {
    /// The checkpoint generations' root.
    pub checkpoint: &'a Path,
    /// The deployable best weights.
    pub best_weights: &'a Path,
    /// The log beside the checkpoint.
    pub log_path: &'a Path,
    /// The log's header line.
    pub log_header: &'a str,
    /// The log column of the score, and whether `a` beats `b`.
    pub score_column: usize,
    /// Whether score `a` beats score `b`.
    pub better: fn(f32, f32) -> bool,
    /// The score before the first epoch (what any epoch beats).
    pub worst: f32,
}

impl<'a> EpochFiles<'a> {
    /// The files of a trainer whose score is better the higher it is (every trainer here but the VAE's).
    pub fn maximising(
        checkpoint: &'a Path,
        best_weights: &'a Path,
        log_path: &'a Path,
        log_header: &'a str,
        score_column: usize,
    ) -> Self {
        Self {
            checkpoint,
            best_weights,
            log_path,
            log_header,
            score_column,
            better: |a, b| a > b,
            worst: f32::NEG_INFINITY,
        }
    }
}

/// Trains up to `epochs` epochs (from the newest checkpoint with `resume`): after every epoch the log row, the
/// best weights when the epoch beat every one before, and a checkpoint generation. Returns the log.
pub fn run_epochs(
    model: &mut dyn EpochTraining,
    files: &EpochFiles<'_>,
    epochs: usize,
    resume: bool,
) -> Result<String> {
    let mut log = files.log_header.to_string();
    if resume {
        log = resume_epoch_trainer(
            files.checkpoint,
            |path| model.load_state(path),
            files.best_weights,
            files.log_path,
        )?;
        eprintln!("continuing at epoch {}", model.epoch());
    }
    // The best score so far (the log rounds it, which is close enough for a resumed run).
    let mut best = best_in_log(&log, files.score_column, files.worst, files.better).1;
    let bar = crate::ui::progress_bar(
        epochs.saturating_sub(model.epoch()) as u64,
        "{elapsed_precise} [{bar:30}] epoch {pos}/{len} {msg}",
    );
    while model.epoch() < epochs {
        let epoch = model.epoch() + 1;
        let outcome = model.train_epoch(&bar)?;
        log.push_str(&outcome.row);
        log.push('\n');
        // The deployable weights are those of the best validation score so far (later epochs may overfit).
        if (files.better)(outcome.score, best) {
            best = outcome.score;
            model.save_weights(files.best_weights)?;
        }
        write_epoch_generation(
            files.checkpoint,
            epoch as u64,
            |path| model.save_state(path),
            files.best_weights,
            &log,
            files.log_path,
        )?;
        crate::ui::say(&bar, format!("epoch {epoch}: {}", outcome.line));
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(log)
}
