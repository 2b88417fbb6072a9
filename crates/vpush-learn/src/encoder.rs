//! The trained VAE as the environment's map encoder, run as a plain-Rust forward of the encoder half.
//!
//! The planning step has a 1 ms budget and candle's CPU convolutions spent 1.06 ms on the encoder's 6.3 M
//! multiply-adds of one 48 x 96 input (criterion median); the direct kernel of [`crate::conv`], 0.32 ms. The
//! layers are the VAE's own ([`Vae::encoder_specs`]), packed from its weights.

use std::sync::Arc;
use vpush_env::{MapEncoder, LATENT_LEN};

use vpush_map::OccupancyHeightMap;

use crate::conv::PackedConv;
use crate::map_input::{input_from_map, INPUT_COLS, INPUT_LEN, INPUT_ROWS};
use crate::simd::with_wide_vectors;
use crate::{LearnError, Vae};

/// The encoder half of a [`Vae`] as plain arrays: the latent mean of one map without candle. The same
/// arithmetic as [`Vae::encode`] up to the order of the sums; a test holds the two together.
#[derive(Clone, Debug)]
pub struct VaeEncoderWeights {
    layers: Vec<PackedConv>,
    latent: usize,
    /// `[row][col][channel][latent]` of the last feature map (candle flattens it channel first).
    to_mean: Vec<f32>,
    mean_bias: Vec<f32>,
}

impl VaeEncoderWeights {
    /// The current weights of a model.
    pub fn of(vae: &Vae) -> Result<Self, LearnError> {
        let specs = vae.encoder_specs();
        let mut layers = Vec::with_capacity(specs.len());
        for (spec, (w, b)) in specs.iter().zip(vae.encoder_weights()) {
            layers.push(spec.pack(w, &b.to_vec1::<f32>()?)?);
        }
        let c_in = specs.last().map_or(1, |s| s.c_out);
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
            (x, rows, cols) = layer.forward(&x, rows, cols);
            for v in &mut x {
                *v = v.max(0.0);
            }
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
