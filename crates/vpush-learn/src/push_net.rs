//! The push network (the paper's sec. III-D): five blocks of a 3 x 3 convolution, optional BatchNorm, ReLU and
//! 2 x 2 max-pooling, then one output: the logit of a good push under the label rule (the paper's objective),
//! or the push's predicted utility ([`PushObjective`]). Either way the scorer pushes the proposal that scores
//! highest.
//!
//! The reference network had 32 to 64 channels on 400 x 400 crops (about 111 k weights, 0.1 s per scene on a
//! GPU). On 32 x 32 crops and 8 to 32 channels it scores a scene's 130 proposals within the 20 ms decision
//! budget on a CPU; the channels are configurable.

use std::path::Path;
use vpush_core::setting::{check, check_each, check_positive};
use vpush_push::PUSH_MAP_CHANNELS;

use candle_core::{Device, Tensor, Var, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::conv::{ConvSpec, PackedConv};
use crate::params::{load_tensors, save_tensors};
use crate::simd::with_wide_vectors;
use crate::{LearnError, ParamSet};

/// Blocks of the network (each halves the crop).
pub const PUSH_NET_BLOCKS: usize = 5;

/// The architecture and its training schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushNetConfig {
    /// Output channels of the five blocks.
    pub channels: [usize; PUSH_NET_BLOCKS],
    /// BatchNorm after each convolution (the reference code's blocks 1 to 4 had it; the paper names none).
    pub batch_norm: bool,
    /// Adam's learning rate (the paper: 1e-4).
    pub learning_rate: f64,
    /// Push maps per batch (the reference: 32).
    pub batch: usize,
    /// Epochs.
    pub epochs: usize,
    /// Also train on push maps mirrored across the push axis (the physics of a mirrored scene is the mirror).
    pub mirror: bool,
    /// What the output is trained to be.
    pub objective: PushObjective,
}

/// What the push network's one output learns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PushObjective {
    /// The paper's: the logit of a good push under `[push.label]` (binary cross-entropy). A scorer trained so
    /// learns which pushes are gentle enough, not which uncover the most.
    Label,
    /// The push's measured utility under `[push.utility]` in percent of the region (squared error): how much
    /// it uncovers less what it disturbs, so the highest-scoring push is the best trade-off, not merely an
    /// acceptable one.
    #[default]
    Utility,
}

/// Utility targets are trained in percent of the region, so they span about the range of a logit.
pub const UTILITY_TARGET_SCALE: f32 = 100.0;

impl Default for PushNetConfig {
    fn default() -> Self {
        Self {
            channels: [8, 16, 16, 32, 32],
            batch_norm: false,
            learning_rate: 1e-4,
            batch: 32,
            epochs: 12,
            mirror: true,
            objective: PushObjective::Utility,
        }
    }
}

impl PushNetConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), LearnError> {
        check_each("push.net.channels", &self.channels, 1, 1024)?;
        check_positive("push.net.learning_rate", self.learning_rate, 1.0)?;
        check("push.net.batch", self.batch, 1, 16_384)?;
        check("push.net.epochs", self.epochs, 0, 100_000)?;
        Ok(())
    }
}

/// Running statistics of one BatchNorm layer (not trained by gradient; saved with the weights).
#[derive(Clone, Debug)]
struct RunningStats {
    mean: Var,
    var: Var,
}

/// BatchNorm's momentum for the running statistics (PyTorch's default).
const BN_MOMENTUM: f64 = 0.1;
const BN_EPS: f64 = 1e-5;

/// The model.
#[derive(Clone, Debug)]
pub struct PushNet {
    config: PushNetConfig,
    input_size: usize,
    params: ParamSet,
    /// BatchNorm's running statistics: saved and loaded with the weights, never given to the optimiser.
    buffers: ParamSet,
    convs: Vec<(Var, Var)>,
    norms: Vec<(Var, Var, RunningStats)>,
    head: (Var, Var),
}

impl PushNet {
    /// A fresh model for square push maps of `input_size` pixels (a multiple of 32), initialised from `seed`.
    pub fn new(config: PushNetConfig, input_size: usize, seed: u64) -> Result<Self, LearnError> {
        config.validate()?;
        let reduce = 1usize << PUSH_NET_BLOCKS;
        if input_size == 0 || !input_size.is_multiple_of(reduce) {
            return Err(LearnError::InvalidConfig(format!(
                "push maps of {input_size} pixels: the network needs a positive multiple of {reduce}"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut params, mut buffers) = (ParamSet::new(), ParamSet::new());
        let (mut convs, mut norms) = (Vec::new(), Vec::new());
        let mut c_in = PUSH_MAP_CHANNELS;
        let dev = &Device::Cpu;
        for (k, &c) in config.channels.iter().enumerate() {
            let bound = 1.0 / ((c_in * 9) as f32).sqrt();
            let w = params.uniform(
                &format!("conv{k}.weight"),
                &[c, c_in, 3, 3],
                bound,
                &mut rng,
            )?;
            let b = params.uniform(&format!("conv{k}.bias"), &[c], bound, &mut rng)?;
            convs.push((w, b));
            if config.batch_norm {
                let gamma = params.push(
                    &format!("bn{k}.weight"),
                    Tensor::ones(c, candle_core::DType::F32, dev)?,
                )?;
                let beta = params.push(
                    &format!("bn{k}.bias"),
                    Tensor::zeros(c, candle_core::DType::F32, dev)?,
                )?;
                let stats = RunningStats {
                    mean: buffers.push(
                        &format!("bn{k}.running_mean"),
                        Tensor::zeros(c, candle_core::DType::F32, dev)?,
                    )?,
                    var: buffers.push(
                        &format!("bn{k}.running_var"),
                        Tensor::ones(c, candle_core::DType::F32, dev)?,
                    )?,
                };
                norms.push((gamma, beta, stats));
            }
            c_in = c;
        }
        let side = input_size / reduce;
        let features = c_in * side * side;
        let bound = 1.0 / (features as f32).sqrt();
        let head = (
            params.uniform("head.weight", &[features, 1], bound, &mut rng)?,
            params.uniform("head.bias", &[1], bound, &mut rng)?,
        );
        Ok(Self {
            config,
            input_size,
            params,
            buffers,
            convs,
            norms,
            head,
        })
    }

    /// The blocks' convolutions: 3 x 3, stride 1, padding 1 (each block's pooling then halves the map).
    pub fn conv_specs(&self) -> Vec<ConvSpec> {
        ConvSpec::stack(PUSH_MAP_CHANNELS, &self.config.channels, 3, 1, 1)
    }

    /// The configuration.
    pub fn config(&self) -> &PushNetConfig {
        &self.config
    }

    /// Pixels per side of the push maps it takes.
    pub fn input_size(&self) -> usize {
        self.input_size
    }

    /// The trainable parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// Values per push map.
    pub fn input_len(&self) -> usize {
        PUSH_MAP_CHANNELS * self.input_size * self.input_size
    }

    /// A (batch, channels, size, size) tensor of push maps laid out one after another.
    pub fn batch_tensor(&self, maps: &[f32]) -> Result<Tensor, LearnError> {
        let len = self.input_len();
        if maps.is_empty() || !maps.len().is_multiple_of(len) {
            return Err(LearnError::Data(format!(
                "{} values is not a whole number of {PUSH_MAP_CHANNELS} x {s} x {s} push maps",
                maps.len(),
                s = self.input_size
            )));
        }
        Ok(Tensor::from_slice(
            maps,
            (
                maps.len() / len,
                PUSH_MAP_CHANNELS,
                self.input_size,
                self.input_size,
            ),
            &Device::Cpu,
        )?)
    }

    /// Logits (batch,) of a batch tensor. `training` normalises with the batch's statistics and updates the
    /// running ones; otherwise the running statistics are used, so inference does not depend on the batch.
    pub fn forward(&self, x: &Tensor, training: bool) -> Result<Tensor, LearnError> {
        let mut h = x.clone();
        for (k, (spec, (w, b))) in self.conv_specs().iter().zip(&self.convs).enumerate() {
            h = spec.forward(&h, w.as_tensor(), b.as_tensor())?;
            if let Some((gamma, beta, stats)) = self.norms.get(k) {
                h = batch_norm(&h, gamma, beta, stats, training)?;
            }
            h = h.relu()?.max_pool2d(2)?;
        }
        let h = h.flatten_from(1)?;
        Ok(h.matmul(self.head.0.as_tensor())?
            .broadcast_add(self.head.1.as_tensor())?
            .squeeze(D::Minus1)?)
    }

    /// Mean binary cross-entropy (with logits) of a batch of push maps against 0/1 labels, as a tensor to
    /// backpropagate (training mode).
    pub fn loss(&self, maps: &[f32], targets: &[f32]) -> Result<Tensor, LearnError> {
        let x = self.batch_tensor(maps)?;
        let n = x.dim(0)?;
        if targets.len() != n {
            return Err(LearnError::Data(format!(
                "{} targets for {n} push maps",
                targets.len()
            )));
        }
        let outputs = self.forward(&x, true)?;
        let t = Tensor::from_slice(targets, n, &Device::Cpu)?;
        objective_loss(self.config.objective, &outputs, &t)
    }

    /// Logits of push maps (inference: running statistics, no gradient).
    pub fn logits(&self, maps: &[f32]) -> Result<Vec<f32>, LearnError> {
        let x = self.batch_tensor(maps)?;
        Ok(self.forward(&x, false)?.detach().to_vec1()?)
    }

    /// Weights and BatchNorm statistics under names with a prefix.
    pub fn named_tensors(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = self.params.named_tensors(prefix);
        out.extend(self.buffers.named_tensors(prefix));
        out
    }

    /// Restores what [`Self::named_tensors`] wrote.
    pub fn assign_from(
        &self,
        tensors: &std::collections::HashMap<String, Tensor>,
        prefix: &str,
        path: &Path,
    ) -> Result<(), LearnError> {
        self.params.assign_from(tensors, prefix, path)?;
        self.buffers.assign_from(tensors, prefix, path)
    }

    /// Saves the weights to a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        save_tensors(self.named_tensors(""), path)
    }

    /// Loads weights written by [`Self::save`] (same configuration and input size).
    pub fn load_weights(&self, path: &Path) -> Result<(), LearnError> {
        self.assign_from(&load_tensors(path)?, "", path)
    }
}

/// One block of [`PushNetWeights`]: the convolution (starting from zero), then per output channel the bias and
/// BatchNorm folded into one affine map, 2 x 2 max-pooling and ReLU.
#[derive(Clone, Debug)]
struct PlainBlock {
    conv: PackedConv,
    scale: Vec<f32>,
    shift: Vec<f32>,
}

/// A snapshot of a [`PushNet`]'s weights for inference without candle, its blocks packed for the direct kernel
/// of [`crate::conv`] with BatchNorm folded in: candle's CPU convolution and pooling took 36 ms for a scene's
/// 140 push maps. The same arithmetic as [`PushNet::forward`] in inference mode up to the order of the sums; a
/// test holds the two together.
#[derive(Clone, Debug)]
pub struct PushNetWeights {
    input_size: usize,
    blocks: Vec<PlainBlock>,
    /// Over the last feature map flattened channel first (candle's order).
    head_weight: Vec<f32>,
    head_bias: f32,
}

impl PushNetWeights {
    /// The network's current weights.
    pub fn of(net: &PushNet) -> Result<Self, LearnError> {
        let mut blocks = Vec::new();
        for (k, (spec, (w, b))) in net.conv_specs().iter().zip(&net.convs).enumerate() {
            let c_out = spec.c_out;
            let bias: Vec<f32> = b.as_tensor().to_vec1()?;
            // conv + bias, then BN: (conv + bias - mean) * s + beta = conv * s + shift.
            let (scale, shift) = match net.norms.get(k) {
                Some((gamma, beta, stats)) => {
                    let (g, be): (Vec<f32>, Vec<f32>) =
                        (gamma.as_tensor().to_vec1()?, beta.as_tensor().to_vec1()?);
                    let (m, v): (Vec<f32>, Vec<f32>) = (
                        stats.mean.as_tensor().to_vec1()?,
                        stats.var.as_tensor().to_vec1()?,
                    );
                    (0..c_out)
                        .map(|o| {
                            let s = g[o] / (v[o] + BN_EPS as f32).sqrt();
                            (s, (bias[o] - m[o]) * s + be[o])
                        })
                        .unzip()
                }
                None => (vec![1.0; c_out], bias),
            };
            blocks.push(PlainBlock {
                conv: spec.pack(w.as_tensor(), &vec![0.0; c_out])?,
                scale,
                shift,
            });
        }
        Ok(Self {
            input_size: net.input_size,
            blocks,
            head_weight: net.head.0.as_tensor().flatten_all()?.to_vec1()?,
            head_bias: net
                .head
                .1
                .as_tensor()
                .to_vec1::<f32>()?
                .first()
                .copied()
                .unwrap_or(0.0),
        })
    }

    /// Values per push map.
    pub fn input_len(&self) -> usize {
        PUSH_MAP_CHANNELS * self.input_size * self.input_size
    }

    /// Logits of push maps laid out one after another, in parallel over the maps.
    pub fn logits(&self, maps: &[f32]) -> Result<Vec<f32>, LearnError> {
        let len = self.input_len();
        if maps.is_empty() || !maps.len().is_multiple_of(len) {
            return Err(LearnError::Data(format!(
                "{} values is not a whole number of push maps of {len}",
                maps.len()
            )));
        }
        Ok(maps
            .par_chunks(len)
            .map(|map| {
                with_wide_vectors(
                    #[inline(always)]
                    || self.logit(map),
                )
            })
            .collect())
    }

    /// The logit of one push map (`[channel][row][col]`).
    #[inline(always)]
    fn logit(&self, map: &[f32]) -> f32 {
        let n = self.input_size;
        // The kernel's layout, `[row][col][channel]`.
        let mut x = vec![0.0f32; map.len()];
        for c in 0..PUSH_MAP_CHANNELS {
            for p in 0..n * n {
                x[p * PUSH_MAP_CHANNELS + c] = map[c * n * n + p];
            }
        }
        let (mut rows, mut cols) = (n, n);
        for block in &self.blocks {
            let (conv, r, c) = block.conv.forward(&x, rows, cols);
            (x, rows, cols) = block.pool(&conv, r, c);
        }
        let channels = self
            .blocks
            .last()
            .map_or(PUSH_MAP_CHANNELS, |b| b.conv.spec().c_out);
        let pixels = rows * cols;
        let mut sum = 0.0f32;
        for (k, w) in self.head_weight.iter().enumerate() {
            let (c, p) = (k / pixels, k % pixels);
            sum += w * x[p * channels + c];
        }
        self.head_bias + sum
    }
}

impl PlainBlock {
    /// The affine map, 2 x 2 max-pooling and ReLU of a convolution's output `[rows][cols][c_out]`.
    #[inline(always)]
    fn pool(&self, conv: &[f32], rows: usize, cols: usize) -> (Vec<f32>, usize, usize) {
        let channels = self.scale.len();
        let (half_r, half_c) = (rows / 2, cols / 2);
        let mut out = vec![0.0f32; half_r * half_c * channels];
        for r in 0..half_r {
            for c in 0..half_c {
                let at = |rr: usize, cc: usize, o: usize| conv[(rr * cols + cc) * channels + o];
                for o in 0..channels {
                    let (sc, sh) = (self.scale[o], self.shift[o]);
                    let m = (at(2 * r, 2 * c, o) * sc + sh)
                        .max(at(2 * r, 2 * c + 1, o) * sc + sh)
                        .max(at(2 * r + 1, 2 * c, o) * sc + sh)
                        .max(at(2 * r + 1, 2 * c + 1, o) * sc + sh);
                    out[(r * half_c + c) * channels + o] = m.max(0.0);
                }
            }
        }
        (out, half_r, half_c)
    }
}

fn batch_norm(
    h: &Tensor,
    gamma: &Var,
    beta: &Var,
    stats: &RunningStats,
    training: bool,
) -> Result<Tensor, LearnError> {
    let (mean, var) = if training {
        // Statistics over batch and pixels, per channel.
        let mean = h.mean_keepdim(0)?.mean_keepdim(2)?.mean_keepdim(3)?;
        let centred = h.broadcast_sub(&mean)?;
        let var = centred
            .sqr()?
            .mean_keepdim(0)?
            .mean_keepdim(2)?
            .mean_keepdim(3)?;
        let blend = |running: &Var, batch: &Tensor| -> Result<(), LearnError> {
            let batch = batch.detach().flatten_all()?;
            let next = ((running.as_tensor() * (1.0 - BN_MOMENTUM))? + (batch * BN_MOMENTUM)?)?;
            running.set(&next)?;
            Ok(())
        };
        blend(&stats.mean, &mean)?;
        blend(&stats.var, &var)?;
        (mean, var)
    } else {
        (
            stats.mean.as_tensor().reshape((1, (), 1, 1))?,
            stats.var.as_tensor().reshape((1, (), 1, 1))?,
        )
    };
    let normed = h
        .broadcast_sub(&mean)?
        .broadcast_div(&(var + BN_EPS)?.sqrt()?)?;
    Ok(normed
        .broadcast_mul(&gamma.as_tensor().reshape((1, (), 1, 1))?)?
        .broadcast_add(&beta.as_tensor().reshape((1, (), 1, 1))?)?)
}

/// The training loss of `objective`: binary cross-entropy on logits, or the mean squared error.
pub fn objective_loss(
    objective: PushObjective,
    outputs: &Tensor,
    targets: &Tensor,
) -> Result<Tensor, LearnError> {
    match objective {
        PushObjective::Label => bce_with_logits(outputs, targets),
        PushObjective::Utility => Ok((outputs - targets)?.sqr()?.mean_all()?),
    }
}

/// Mean of the numerically stable BCE with logits: max(l, 0) - l t + ln(1 + e^{-|l|}).
pub fn bce_with_logits(logits: &Tensor, targets: &Tensor) -> Result<Tensor, LearnError> {
    let softplus_neg_abs = (logits.abs()?.neg()?.exp()? + 1.0)?.log()?;
    Ok(((logits.relu()? - (logits * targets)?)? + softplus_neg_abs)?.mean_all()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bce_matches_a_hand_computed_value() {
        let dev = &Device::Cpu;
        let l = Tensor::new(&[0.0f32, 2.0, -1.0], dev).expect("tensor");
        let t = Tensor::new(&[1.0f32, 0.0, 0.0], dev).expect("tensor");
        let got: f32 = bce_with_logits(&l, &t)
            .expect("loss")
            .to_scalar()
            .expect("scalar");
        // -ln(sigmoid(0)), -ln(1 - sigmoid(2)), -ln(1 - sigmoid(-1)).
        let want = (2f32.ln() + (1.0 + 2f32.exp()).ln() + (1.0 + (-1f32).exp()).ln()) / 3.0;
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    }

    #[test]
    fn inputs_that_are_not_a_multiple_of_32_pixels_are_refused() {
        assert!(PushNet::new(PushNetConfig::default(), 40, 0).is_err());
        let net = PushNet::new(PushNetConfig::default(), 32, 0).expect("net");
        assert!(net.logits(&[0.0; 10]).is_err());
        assert_eq!(
            net.logits(&vec![0.5; 2 * net.input_len()])
                .expect("logits")
                .len(),
            2
        );
    }

    #[test]
    fn the_plain_forward_agrees_with_candle() {
        for batch_norm in [false, true] {
            let config = PushNetConfig {
                batch_norm,
                ..PushNetConfig::default()
            };
            let net = PushNet::new(config, 32, 3).expect("net");
            let len = net.input_len();
            let maps: Vec<f32> = (0..3 * len)
                .map(|i| ((i * 37) % 101) as f32 / 101.0)
                .collect();
            // A training pass moves the BatchNorm statistics off their initial values.
            net.loss(&maps, &[1.0, 0.0, 1.0]).expect("loss");
            let want = net.logits(&maps).expect("candle");
            let got = PushNetWeights::of(&net)
                .expect("weights")
                .logits(&maps)
                .expect("plain");
            for (a, b) in got.iter().zip(&want) {
                assert!(
                    (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                    "{a} vs {b} (bn {batch_norm})"
                );
            }
        }
    }

    #[test]
    fn batch_norm_inference_does_not_depend_on_the_batch() {
        let config = PushNetConfig {
            batch_norm: true,
            ..PushNetConfig::default()
        };
        let net = PushNet::new(config, 32, 1).expect("net");
        let len = net.input_len();
        let a: Vec<f32> = (0..len).map(|i| (i % 7) as f32 / 7.0).collect();
        let b: Vec<f32> = (0..len).map(|i| (i % 3) as f32 / 3.0).collect();
        // One training step moves the running statistics away from their initial values.
        let labels = [1.0, 0.0];
        let both: Vec<f32> = a.iter().chain(&b).copied().collect();
        net.loss(&both, &labels).expect("loss");
        let alone = net.logits(&a).expect("logits")[0];
        let batched = net.logits(&both).expect("logits")[0];
        assert_eq!(alone, batched);
    }
}
