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
