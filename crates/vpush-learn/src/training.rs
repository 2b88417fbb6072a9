//! What every supervised training loop here shares: a seeded batch order and checkpoints that hold the
//! weights, the optimiser, the generator and the epoch, so a resumed run continues exactly.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::noise::{rng_from_tensors, rng_tensors};
use crate::params::{load_tensors, save_tensors};
use crate::{Adam, LearnError};

/// Shuffles in place (Fisher-Yates), drawing from `rng`.
pub(crate) fn shuffle(rng: &mut ChaCha8Rng, items: &mut [usize]) {
    for i in (1..items.len()).rev() {
        items.swap(i, rng.random_range(0..=i));
    }
}

/// Writes a checkpoint: the model's tensors (already prefixed), the optimiser under `adam.`, the generator
/// under `rng.` and the epoch.
pub(crate) fn save_checkpoint(
    mut model: Vec<(String, Tensor)>,
    adam: &Adam,
    rng: &ChaCha8Rng,
    epoch: usize,
    path: &Path,
) -> Result<(), LearnError> {
    model.extend(adam.named_state("adam.")?);
    model.extend(rng_tensors(rng, "rng.")?);
    model.push(("epoch".into(), Tensor::new(&[epoch as i64], &Device::Cpu)?));
    save_tensors(model, path)
}

/// Reads a checkpoint of [`save_checkpoint`]: restores the optimiser and the generator and returns the tensors
/// (for the caller to restore its model from) and the epoch.
pub(crate) fn load_checkpoint(
    path: &Path,
    adam: &mut Adam,
    rng: &mut ChaCha8Rng,
) -> Result<(HashMap<String, Tensor>, usize), LearnError> {
    let t = load_tensors(path)?;
    adam.restore(&t, "adam.", path)?;
    *rng = rng_from_tensors(&t, "rng.", path)?;
    let epoch = t
        .get("epoch")
        .ok_or_else(|| LearnError::checkpoint(path, "no epoch"))?
        .to_vec1::<i64>()?;
    let epoch = epoch.first().copied().unwrap_or(0).max(0) as usize;
    Ok((t, epoch))
}
