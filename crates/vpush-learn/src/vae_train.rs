//! Training the VAE on recorded maps: loading `vpush-maps/1` files, a split by episode seed, epochs of Adam,
//! validation, checkpoints that resume exactly, and a picture of inputs against reconstructions.

use std::io::BufReader;
use std::path::{Path, PathBuf};
use vpush_formats::DatasetReader;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::map_input::{input_from_snapshot, INPUT_LEN};
use crate::noise::standard_normal;
use crate::training::{load_checkpoint, save_checkpoint, shuffle};
use crate::{Adam, LearnError, Vae, VaeConfig, VaeLoss};

/// Network inputs of recorded maps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapInputs {
    /// The inputs, [`INPUT_LEN`] values each.
    pub inputs: Vec<f32>,
    /// The episode seed of each.
    pub seeds: Vec<u64>,
}

impl MapInputs {
    /// Number of maps.
    pub fn len(&self) -> usize {
        self.seeds.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.seeds.is_empty()
    }

    /// The input of map `i`.
    pub fn input(&self, i: usize) -> &[f32] {
        &self.inputs[i * INPUT_LEN..(i + 1) * INPUT_LEN]
    }
}

/// Reads every record of the given dataset files (in order) as network inputs.
pub fn load_map_inputs(paths: &[PathBuf]) -> Result<MapInputs, LearnError> {
    let mut out = MapInputs::default();
    let mut input = vec![0.0; INPUT_LEN];
    for path in paths {
        let file = std::fs::File::open(path).map_err(|e| LearnError::io(path, e))?;
        let mut reader = DatasetReader::new(BufReader::new(file))?;
        let (rows, cols) = (reader.header().rows, reader.header().cols);
        while let Some(snapshot) = reader.next_record()? {
            input_from_snapshot(&snapshot, rows, cols, &mut input);
            out.inputs.extend_from_slice(&input);
            out.seeds.push(snapshot.seed);
        }
    }
    if out.is_empty() {
        return Err(LearnError::Data(
            "no maps in the given dataset files".into(),
        ));
    }
    Ok(out)
}

/// Whether an episode seed belongs to the validation split (one in ten, by seed, so no episode is in both).
pub fn is_validation_seed(seed: u64) -> bool {
    seed % 10 == 9
}

/// The VAE, its optimiser and its position in training.
pub struct VaeTrainer {
    vae: Vae,
    adam: Adam,
    rng: ChaCha8Rng,
    epoch: usize,
}

impl VaeTrainer {
    /// A fresh model and optimiser.
    pub fn new(config: VaeConfig, seed: u64) -> Result<Self, LearnError> {
        let vae = Vae::new(config, seed)?;
        let adam = Adam::new(vae.params(), vae.config().learning_rate)?;
        Ok(Self {
            vae,
            adam,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0FAE),
            epoch: 0,
        })
    }

    /// The model.
    pub fn vae(&self) -> &Vae {
        &self.vae
    }

    /// Epochs completed.
    pub fn epoch(&self) -> usize {
        self.epoch
    }

    /// One epoch over the training split in a seeded order; `on_batch(done, total, loss)` after each batch.
    /// Returns the mean loss.
    pub fn train_epoch(
        &mut self,
        data: &MapInputs,
        on_batch: &mut dyn FnMut(usize, usize, VaeLoss),
    ) -> Result<VaeLoss, LearnError> {
        let mut order: Vec<usize> = (0..data.len())
            .filter(|&i| !is_validation_seed(data.seeds[i]))
            .collect();
        if order.is_empty() {
            return Err(LearnError::Data("no training maps".into()));
        }
        shuffle(&mut self.rng, &mut order);
        let batch = self.vae.config().batch;
        let total = order.len().div_ceil(batch);
        let mut sum = VaeLoss::default();
        let mut inputs = Vec::with_capacity(batch * INPUT_LEN);
        for (k, chunk) in order.chunks(batch).enumerate() {
            inputs.clear();
            for &i in chunk {
                inputs.extend_from_slice(data.input(i));
            }
            let noise = standard_normal(&mut self.rng, chunk.len() * self.vae.config().latent);
            let (loss, parts) = self.vae.loss(&inputs, &noise)?;
            self.adam.step(&loss.backward()?)?;
            sum.total += parts.total;
            sum.bce += parts.bce;
            sum.kl += parts.kl;
            on_batch(k + 1, total, parts);
        }
        self.epoch += 1;
        let n = total as f32;
        Ok(VaeLoss {
            total: sum.total / n,
            bce: sum.bce / n,
            kl: sum.kl / n,
        })
    }

    /// Mean loss over the validation split, with the latent mean (no sampling noise), so it is deterministic.
    pub fn validate(&self, data: &MapInputs) -> Result<VaeLoss, LearnError> {
        Self::validation_loss(&self.vae, data)
    }

    /// [`Self::validate`] for any model.
    pub fn validation_loss(vae: &Vae, data: &MapInputs) -> Result<VaeLoss, LearnError> {
        let idx: Vec<usize> = (0..data.len())
            .filter(|&i| is_validation_seed(data.seeds[i]))
            .collect();
        if idx.is_empty() {
            return Err(LearnError::Data(
                "no validation maps (episode seeds ending in 9)".into(),
            ));
        }
        let batch = vae.config().batch;
        let mut sum = VaeLoss::default();
        let mut inputs = Vec::new();
        for chunk in idx.chunks(batch) {
            inputs.clear();
            for &i in chunk {
                inputs.extend_from_slice(data.input(i));
            }
            let noise = vec![0.0; chunk.len() * vae.config().latent];
            let (_, parts) = vae.loss(&inputs, &noise)?;
            let w = chunk.len() as f32;
            sum.total += parts.total * w;
            sum.bce += parts.bce * w;
            sum.kl += parts.kl * w;
        }
        let n = idx.len() as f32;
        Ok(VaeLoss {
            total: sum.total / n,
            bce: sum.bce / n,
            kl: sum.kl / n,
        })
    }

    /// Writes weights, optimiser, generator and epoch to one file.
    pub fn save_checkpoint(&self, path: &Path) -> Result<(), LearnError> {
        save_checkpoint(
            self.vae.params().named_tensors("vae."),
            &self.adam,
            &self.rng,
            self.epoch,
            path,
        )
    }

    /// Continues from a checkpoint of a trainer with the same configuration.
    pub fn load_checkpoint(&mut self, path: &Path) -> Result<(), LearnError> {
        let (t, epoch) = load_checkpoint(path, &mut self.adam, &mut self.rng)?;
        self.vae.params().assign_from(&t, "vae.", path)?;
        self.epoch = epoch;
        Ok(())
    }
}

/// Validation inputs and the VAE's reconstructions of them: `count` maps, every 37th validation map, each
/// [`INPUT_LEN`] values row-major. What the reconstruction picture shows.
pub fn validation_reconstructions(
    vae: &Vae,
    data: &MapInputs,
    count: usize,
) -> Result<(Vec<f32>, Vec<f32>), LearnError> {
    let idx: Vec<usize> = (0..data.len())
        .filter(|&i| is_validation_seed(data.seeds[i]))
        .step_by(37)
        .take(count.max(1))
        .collect();
    let mut inputs = Vec::new();
    for &i in &idx {
        inputs.extend_from_slice(data.input(i));
    }
    let recon = vae.reconstruct(&inputs)?;
    Ok((inputs, recon))
}
