//! The trained VAE as the environment's map encoder, run as a plain-Rust forward of the encoder half.
//!
//! The planning step has a 1 ms budget and candle's CPU convolutions spent 1.06 ms on the encoder's 6.3 M
//! multiply-adds of one 48 x 96 input (criterion median). This direct loop, 0.32 ms, keeps a block of an output
//! pixel's channels in registers and reads the weights in the order it uses them.

use std::sync::Arc;
use vpush_env::{MapEncoder, LATENT_LEN};

use vpush_map::OccupancyHeightMap;

use crate::map_input::{input_from_map, INPUT_COLS, INPUT_LEN, INPUT_ROWS};
use crate::simd::with_wide_vectors;
use crate::{LearnError, Vae};

/// Output channels computed together (two AVX registers); the weights are padded to whole blocks.
const LANES: usize = 16;

/// Taps of a 4 x 4 kernel.
const TAPS: usize = 16;

/// One stride-2, 4 x 4, padding-1 convolution followed by ReLU.
#[derive(Clone, Debug)]
struct ConvLayer {
    c_in: usize,
    c_out: usize,
    /// `[block][ky][kx][c_in][LANES]`: one block's weights in the order the loop reads them, zero in the
    /// channels past `c_out`.
    weights: Vec<f32>,
    /// `[block][LANES]`.
    bias: Vec<f32>,
}

/// The encoder half of a [`Vae`] as plain arrays: the latent mean of one map without candle. The same
/// arithmetic as [`Vae::encode`] up to the order of the sums; a test holds the two together.
#[derive(Clone, Debug)]
pub struct VaeEncoderWeights {
    layers: Vec<ConvLayer>,
    latent: usize,
    /// `[row][col][channel][latent]` of the last feature map (candle flattens it channel first).
    to_mean: Vec<f32>,
    mean_bias: Vec<f32>,
}

impl VaeEncoderWeights {
    /// The current weights of a model.
    pub fn of(vae: &Vae) -> Result<Self, LearnError> {
        let mut layers = Vec::new();
        let mut c_in = 1;
        for (w, b) in vae.encoder_weights() {
            let c_out = w.dims()[0];
            let blocks = c_out.div_ceil(LANES);
            let w: Vec<f32> = w.flatten_all()?.to_vec1()?;
            let b: Vec<f32> = b.to_vec1()?;
            let mut weights = vec![0.0; blocks * TAPS * c_in * LANES];
            let mut bias = vec![0.0; blocks * LANES];
            for o in 0..c_out {
                let (block, lane) = (o / LANES, o % LANES);
                bias[o] = b[o];
                for i in 0..c_in {
                    for tap in 0..TAPS {
                        weights[((block * TAPS + tap) * c_in + i) * LANES + lane] =
                            w[(o * c_in + i) * TAPS + tap];
                    }
                }
            }
            layers.push(ConvLayer {
                c_in,
                c_out,
                weights,
                bias,
            });
            c_in = c_out;
        }
        let latent = vae.config().latent;
        let (w, b) = vae.to_latent_weights();
        let outputs = w.dims()[1];
        let w: Vec<f32> = w.flatten_all()?.to_vec1()?;
        let b: Vec<f32> = b.to_vec1()?;
        let pixels = (INPUT_ROWS >> layers.len()) * (INPUT_COLS >> layers.len());
        let mut to_mean = vec![0.0; c_in * pixels * latent];
        for c in 0..c_in {
            for pixel in 0..pixels {
                let from = (c * pixels + pixel) * outputs;
                let to = (pixel * c_in + c) * latent;
                to_mean[to..to + latent].copy_from_slice(&w[from..from + latent]);
            }
        }
        Ok(Self {
            layers,
            latent,
            to_mean,
            mean_bias: b[..latent].to_vec(),
        })
    }

    /// The latent mean of one network input ([`INPUT_LEN`] values).
    pub fn mean(&self, input: &[f32]) -> Result<Vec<f32>, LearnError> {
        if input.len() != INPUT_LEN {
            return Err(LearnError::Data(format!(
                "{} input values; one {INPUT_ROWS} x {INPUT_COLS} map has {INPUT_LEN}",
                input.len()
            )));
        }
        Ok(with_wide_vectors(
            #[inline(always)]
            || self.forward(input),
        ))
    }

    #[inline(always)]
    fn forward(&self, input: &[f32]) -> Vec<f32> {
        // Feature maps are stored `[row][col][channel]`, so one tap's input channels are contiguous.
        let (mut rows, mut cols) = (INPUT_ROWS, INPUT_COLS);
        let mut x = input.to_vec();
        for layer in &self.layers {
            x = layer.forward(&x, rows, cols);
            rows /= 2;
            cols /= 2;
        }
        let mut mean = self.mean_bias.clone();
        for (v, w) in x.iter().zip(self.to_mean.chunks_exact(self.latent)) {
            for (m, w) in mean.iter_mut().zip(w) {
                *m += v * w;
            }
        }
        mean
    }
}

impl ConvLayer {
    /// The ReLU feature map `[rows / 2][cols / 2][c_out]` of `x` (`[rows][cols][c_in]`).
    #[inline(always)]
    fn forward(&self, x: &[f32], rows: usize, cols: usize) -> Vec<f32> {
        let (c_in, c_out) = (self.c_in, self.c_out);
        // Zero padding of one pixel on every side, so the taps need no bounds tests.
        let (pr, pc) = (rows + 2, cols + 2);
        let mut padded = vec![0.0f32; pr * pc * c_in];
        for r in 0..rows {
            let to = ((r + 1) * pc + 1) * c_in;
            padded[to..to + cols * c_in]
                .copy_from_slice(&x[r * cols * c_in..(r + 1) * cols * c_in]);
        }
        let (out_rows, out_cols) = (rows / 2, cols / 2);
        let mut out = vec![0.0f32; out_rows * out_cols * c_out];
        let block_len = TAPS * c_in * LANES;
        for (block, (weights, bias)) in self
            .weights
            .chunks_exact(block_len)
            .zip(self.bias.chunks_exact(LANES))
            .enumerate()
        {
            let first = block * LANES;
            let n = LANES.min(c_out - first);
            for r in 0..out_rows {
                for c in 0..out_cols {
                    let mut acc = [0.0f32; LANES];
                    acc.copy_from_slice(bias);
                    let mut taps = weights.chunks_exact(LANES);
                    for ky in 0..4 {
                        // The four taps of a kernel row are contiguous in the padded row.
                        let from = ((2 * r + ky) * pc + 2 * c) * c_in;
                        for v in &padded[from..from + 4 * c_in] {
                            let Some(w) = taps.next() else { break };
                            for (a, w) in acc.iter_mut().zip(w) {
                                *a += v * w;
                            }
                        }
                    }
                    let pixel = (r * out_cols + c) * c_out + first;
                    for (o, a) in out[pixel..pixel + n].iter_mut().zip(acc) {
                        *o = a.max(0.0);
                    }
                }
            }
        }
        out
    }
}

/// Fills the observation's latent with tanh(mu / 2) of the VAE's latent mean: the observation lives in
/// [-1, 1], and the means of a unit-Gaussian prior mostly lie within +-2.
#[derive(Clone, Debug)]
pub struct VaeEncoder {
    weights: Arc<VaeEncoderWeights>,
}

impl VaeEncoder {
    /// An encoder around a trained model (its latent must be [`LATENT_LEN`] long). It keeps a copy of the
    /// weights: later training of `vae` does not change it.
    pub fn new(vae: Arc<Vae>) -> Result<Self, LearnError> {
        if vae.config().latent != LATENT_LEN {
            return Err(LearnError::InvalidConfig(format!(
                "the observation holds {LATENT_LEN} latent values, the VAE has {}",
                vae.config().latent
            )));
        }
        Ok(Self {
            weights: Arc::new(VaeEncoderWeights::of(&vae)?),
        })
    }

    /// The observation latent of a map.
    pub fn latent(&self, map: &OccupancyHeightMap) -> Result<Vec<f32>, LearnError> {
        let mu = self.weights.mean(&input_from_map(map))?;
        Ok(mu.iter().map(|m| (0.5 * m).tanh()).collect())
    }
}

impl MapEncoder for VaeEncoder {
    fn encode(&self, map: &OccupancyHeightMap, latent: &mut [f32]) {
        // Shapes are fixed by construction, so this cannot fail short of a bug; zeros are the neutral latent.
        match self.latent(map) {
            Ok(v) if v.len() == latent.len() => latent.copy_from_slice(&v),
            _ => latent.fill(0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::VaeConfig;

    fn test_input() -> Vec<f32> {
        (0..INPUT_LEN)
            .map(|i| ((i * 7919) % 1000) as f32 / 1000.0)
            .collect()
    }

    #[test]
    fn the_plain_encoder_agrees_with_candle() {
        // Odd channel counts exercise the padded lanes.
        for channels in [[16, 32, 64, 64], [3, 17, 8, 40]] {
            let config = VaeConfig {
                channels,
                ..VaeConfig::default()
            };
            let vae = Vae::new(config, 5).expect("vae");
            let input = test_input();
            let candle = vae.encode_mean(&input).expect("candle");
            let plain = VaeEncoderWeights::of(&vae).expect("weights");
            let fast = plain.mean(&input).expect("plain");
            assert_eq!(candle.len(), fast.len());
            for (a, b) in candle.iter().zip(&fast) {
                assert!((a - b).abs() < 1e-4 * (1.0 + a.abs()), "{a} vs {b}");
            }
            // The wide-vector build and the portable build round alike.
            assert_eq!(plain.forward(&input), fast);
        }
    }

    #[test]
    fn an_input_of_the_wrong_size_is_an_error() {
        let vae = Vae::new(VaeConfig::default(), 5).expect("vae");
        let plain = VaeEncoderWeights::of(&vae).expect("weights");
        assert!(matches!(plain.mean(&[0.5; 10]), Err(LearnError::Data(_))));
    }
}
