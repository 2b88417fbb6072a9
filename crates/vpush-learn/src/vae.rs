//! The variational autoencoder that compresses a map into the observation's 32 latent values.
//!
//! Four stride-2 convolutions (4 x 4 kernels) take the 48 x 96 probability image to 64 x 3 x 6, a linear layer
//! gives the latent mean and log-variance; the decoder mirrors it with transposed convolutions. The loss is the
//! per-pixel binary cross-entropy (summed) plus beta times the KL divergence to N(0, I), averaged over the batch.

use std::path::Path;
use vpush_core::setting::{check, check_each, check_positive};

use candle_core::{Device, Tensor, Var, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::conv::ConvSpec;
use crate::map_input::{INPUT_COLS, INPUT_LEN, INPUT_ROWS};
use crate::params::{load_tensors, save_tensors};
use crate::{LearnError, ParamSet};

/// The VAE's shape and training settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VaeConfig {
    /// Channels of the four encoder convolutions (the decoder mirrors them).
    pub channels: [usize; 4],
    /// Latent size (the observation holds 32).
    pub latent: usize,
    /// Weight of the KL term.
    pub beta: f64,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Minibatch size.
    pub batch: usize,
    /// Training epochs.
    pub epochs: usize,
}

impl Default for VaeConfig {
    fn default() -> Self {
        Self {
            channels: [16, 32, 64, 64],
            latent: 32,
            beta: 1.0,
            learning_rate: 1e-3,
            batch: 64,
            epochs: 20,
        }
    }
}

impl VaeConfig {
    /// Checks the ranges: a model manifest is input too, and a billion-unit layer must be an error, not an
    /// allocation that aborts.
    pub fn validate(&self) -> Result<(), LearnError> {
        check_each("vae.channels", &self.channels, 1, 1024)?;
        check("vae.latent", self.latent, 1, 4096)?;
        check("vae.beta", self.beta, 0.0, 1e6)?;
        check_positive("vae.learning_rate", self.learning_rate, 1.0)?;
        check("vae.batch", self.batch, 1, 16_384)?;
        check("vae.epochs", self.epochs, 0, 100_000)?;
        Ok(())
    }
}

/// Rows and columns after the four stride-2 convolutions.
const CODE_ROWS: usize = INPUT_ROWS / 16;
const CODE_COLS: usize = INPUT_COLS / 16;

/// Loss values of a batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VaeLoss {
    /// BCE + beta KL per map.
    pub total: f32,
    /// Reconstruction BCE per map (summed over pixels).
    pub bce: f32,
    /// KL divergence per map.
    pub kl: f32,
}

/// The model.
#[derive(Clone, Debug)]
pub struct Vae {
    config: VaeConfig,
    params: ParamSet,
    encoder: Vec<(Var, Var)>,
    to_latent: (Var, Var),
    from_latent: (Var, Var),
    decoder: Vec<(Var, Var)>,
}

fn detach_if(v: &Var, frozen: bool) -> Tensor {
    if frozen {
        v.as_tensor().detach()
    } else {
        v.as_tensor().clone()
    }
}

impl Vae {
    /// A fresh model, initialised from `seed`.
    pub fn new(config: VaeConfig, seed: u64) -> Result<Self, LearnError> {
        config.validate()?;
        if config.latent == 0 || config.channels.contains(&0) || config.batch == 0 {
            return Err(LearnError::InvalidConfig(
                "vae: latent, channels and batch must be positive".into(),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = ParamSet::new();
        let mut encoder = Vec::new();
        let mut c_in = 1;
        for (k, &c) in config.channels.iter().enumerate() {
            let bound = 1.0 / ((c_in * 16) as f32).sqrt();
            let w = params.uniform(&format!("enc{k}.weight"), &[c, c_in, 4, 4], bound, &mut rng)?;
            let b = params.uniform(&format!("enc{k}.bias"), &[c], bound, &mut rng)?;
            encoder.push((w, b));
            c_in = c;
        }
        let code = c_in * CODE_ROWS * CODE_COLS;
        let linear =
            |params: &mut ParamSet, name: &str, i: usize, o: usize, rng: &mut ChaCha8Rng| {
                let bound = 1.0 / (i as f32).sqrt();
                Ok::<_, LearnError>((
                    params.uniform(&format!("{name}.weight"), &[i, o], bound, rng)?,
                    params.uniform(&format!("{name}.bias"), &[o], bound, rng)?,
                ))
            };
        let to_latent = linear(&mut params, "to_latent", code, 2 * config.latent, &mut rng)?;
        let from_latent = linear(&mut params, "from_latent", config.latent, code, &mut rng)?;
        let mut decoder = Vec::new();
        let mut outs: Vec<usize> = config.channels.iter().rev().skip(1).copied().collect();
        outs.push(1);
        for (k, &c) in outs.iter().enumerate() {
            // Transposed-convolution weights are (in, out, k, k); PyTorch's fan-in for them is out x k x k.
            let bound = 1.0 / ((c * 16) as f32).sqrt();
            let w = params.uniform(&format!("dec{k}.weight"), &[c_in, c, 4, 4], bound, &mut rng)?;
            let b = params.uniform(&format!("dec{k}.bias"), &[c], bound, &mut rng)?;
            decoder.push((w, b));
            c_in = c;
        }
        Ok(Self {
            config,
            params,
            encoder,
            to_latent,
            from_latent,
            decoder,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VaeConfig {
        &self.config
    }

    /// The parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// The encoder's convolutions, first layer first: 4 x 4, stride 2, padding 1, each halving the map.
    pub fn encoder_specs(&self) -> Vec<ConvSpec> {
        ConvSpec::stack(1, &self.config.channels, 4, 2, 1)
    }

    /// Weights (out, in, 4, 4) and biases of the encoder's convolutions, first layer first.
    pub(crate) fn encoder_weights(&self) -> impl Iterator<Item = (&Tensor, &Tensor)> {
        self.encoder
            .iter()
            .map(|(w, b)| (w.as_tensor(), b.as_tensor()))
    }

    /// Weight (code, 2 latent) and bias of the layer that gives the latent mean and log-variance.
    pub(crate) fn to_latent_weights(&self) -> (&Tensor, &Tensor) {
        (self.to_latent.0.as_tensor(), self.to_latent.1.as_tensor())
    }

    /// Latent mean and log-variance of a (batch, 1, rows, cols) input.
    pub fn encode(&self, x: &Tensor, frozen: bool) -> Result<(Tensor, Tensor), LearnError> {
        let mut h = x.clone();
        for (spec, (w, b)) in self.encoder_specs().iter().zip(&self.encoder) {
            h = spec
                .forward(&h, &detach_if(w, frozen), &detach_if(b, frozen))?
                .relu()?;
        }
        let h = h.flatten_from(1)?;
        let out = h
            .matmul(&detach_if(&self.to_latent.0, frozen))?
            .broadcast_add(&detach_if(&self.to_latent.1, frozen))?;
        let latent = self.config.latent;
        Ok((
            out.narrow(D::Minus1, 0, latent)?,
            out.narrow(D::Minus1, latent, latent)?.clamp(-10.0, 10.0)?,
        ))
    }

    /// Logits of the reconstruction (batch, 1, rows, cols) of latents (batch, latent).
    pub fn decode(&self, z: &Tensor) -> Result<Tensor, LearnError> {
        let batch = z.dim(0)?;
        let c = self.config.channels[3];
        let mut h = z
            .matmul(self.from_latent.0.as_tensor())?
            .broadcast_add(self.from_latent.1.as_tensor())?
            .relu()?
            .reshape((batch, c, CODE_ROWS, CODE_COLS))?;
        let last = self.decoder.len() - 1;
        for (k, (w, b)) in self.decoder.iter().enumerate() {
            h = h
                .conv_transpose2d(w.as_tensor(), 1, 0, 2, 1)?
                .broadcast_add(&b.as_tensor().reshape((1, (), 1, 1))?)?;
            if k < last {
                h = h.relu()?;
            }
        }
        Ok(h)
    }

    fn batch_tensor(inputs: &[f32]) -> Result<(Tensor, usize), LearnError> {
        if inputs.is_empty() || !inputs.len().is_multiple_of(INPUT_LEN) {
            return Err(LearnError::Data(format!(
                "{} input values is not a whole number of {INPUT_ROWS} x {INPUT_COLS} maps",
                inputs.len()
            )));
        }
        let n = inputs.len() / INPUT_LEN;
        Ok((
            Tensor::from_slice(inputs, (n, 1, INPUT_ROWS, INPUT_COLS), &Device::Cpu)?,
            n,
        ))
    }

    /// The loss of a batch of inputs with reparameterisation noise (batch x latent), as a tensor to
    /// backpropagate, and its parts.
    pub fn loss(&self, inputs: &[f32], noise: &[f32]) -> Result<(Tensor, VaeLoss), LearnError> {
        let (x, n) = Self::batch_tensor(inputs)?;
        let (mu, log_var) = self.encode(&x, false)?;
        let eps = Tensor::from_slice(noise, (n, self.config.latent), &Device::Cpu)?;
        let z = (&mu + ((&log_var * 0.5)?.exp()? * eps)?)?;
        let logits = self.decode(&z)?;
        // Stable BCE with logits: max(l, 0) - l t + ln(1 + e^{-|l|}).
        let softplus_neg_abs = (logits.abs()?.neg()?.exp()? + 1.0)?.log()?;
        let bce = ((logits.relu()? - (&logits * &x)?)? + softplus_neg_abs)?
            .sum_all()?
            .affine(1.0 / n as f64, 0.0)?;
        let kl = ((log_var.exp()? + mu.sqr()?)? - &log_var)?
            .affine(1.0, -1.0)?
            .sum_all()?
            .affine(0.5 / n as f64, 0.0)?;
        let total = (&bce + (&kl * self.config.beta)?)?;
        let parts = VaeLoss {
            total: total.to_scalar()?,
            bce: bce.to_scalar()?,
            kl: kl.to_scalar()?,
        };
        Ok((total, parts))
    }

    /// Latent means of a batch of inputs, (batch x latent) row-major.
    pub fn encode_mean(&self, inputs: &[f32]) -> Result<Vec<f32>, LearnError> {
        let (x, _) = Self::batch_tensor(inputs)?;
        Ok(self.encode(&x, true)?.0.flatten_all()?.to_vec1()?)
    }

    /// Reconstructed probabilities (from the latent mean) of a batch of inputs.
    pub fn reconstruct(&self, inputs: &[f32]) -> Result<Vec<f32>, LearnError> {
        let (x, _) = Self::batch_tensor(inputs)?;
        let (mu, _) = self.encode(&x, true)?;
        let logits = self.decode(&mu.detach())?;
        let p = (logits.neg()?.exp()? + 1.0)?.recip()?;
        Ok(p.flatten_all()?.to_vec1()?)
    }

    /// Saves the weights to a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        save_tensors(self.params.named_tensors(""), path)
    }

    /// Loads weights written by [`Self::save`] (same configuration).
    pub fn load_weights(&self, path: &Path) -> Result<(), LearnError> {
        self.params.assign_from(&load_tensors(path)?, "", path)
    }
}
