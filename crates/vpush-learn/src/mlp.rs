//! A multilayer perceptron with ReLU between layers: the TQC actor and critics.

use candle_core::{Tensor, Var};
use rand_chacha::ChaCha8Rng;

use crate::{LearnError, ParamSet};

/// Linear layers with ReLU between them (none after the last).
#[derive(Clone, Debug)]
pub struct Mlp {
    layers: Vec<(Var, Var)>,
}

/// Most layers of an MLP.
pub const MAX_LAYERS: usize = 16;
/// Widest layer of an MLP.
pub const MAX_WIDTH: usize = 4096;

impl Mlp {
    /// Creates the layers `sizes[0] -> sizes[1] -> ...` in `params` under `prefix`, initialised as PyTorch does
    /// (uniform in +-1/sqrt(fan_in)).
    pub fn new(
        params: &mut ParamSet,
        prefix: &str,
        sizes: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        // Sizes come from configs and model manifests: bound them before allocating (a billion-unit layer
        // would abort the process, not fail).
        if sizes.len() < 2
            || sizes.len() > MAX_LAYERS + 1
            || sizes.iter().any(|s| !(1..=MAX_WIDTH).contains(s))
        {
            return Err(LearnError::InvalidConfig(format!(
                "{prefix}: an MLP needs 2 to {} sizes, each in [1, {MAX_WIDTH}]: {sizes:?}",
                MAX_LAYERS + 1
            )));
        }
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        for (k, w) in sizes.windows(2).enumerate() {
            let bound = 1.0 / (w[0] as f32).sqrt();
            // Stored as (in, out) so the forward pass is x.matmul(w) without a transpose.
            let weight =
                params.uniform(&format!("{prefix}.{k}.weight"), &[w[0], w[1]], bound, rng)?;
            let bias = params.uniform(&format!("{prefix}.{k}.bias"), &[w[1]], bound, rng)?;
            layers.push((weight, bias));
        }
        Ok(Self { layers })
    }

    /// The layers' (weight, bias) parameters, first layer first.
    pub(crate) fn layers(&self) -> &[(Var, Var)] {
        &self.layers
    }

    /// The forward pass of a (batch, in) input. With `frozen`, the weights are detached: gradients flow to the
    /// input but not to the weights (the actor's loss through the critics).
    pub fn forward(&self, x: &Tensor, frozen: bool) -> Result<Tensor, LearnError> {
        let mut h = x.clone();
        let last = self.layers.len() - 1;
        for (k, (w, b)) in self.layers.iter().enumerate() {
            let (w, b) = if frozen {
                (w.as_tensor().detach(), b.as_tensor().detach())
            } else {
                (w.as_tensor().clone(), b.as_tensor().clone())
            };
            h = h.matmul(&w)?.broadcast_add(&b)?;
            if k < last {
                h = h.relu()?;
            }
        }
        Ok(h)
    }
}

/// A snapshot of an [`Mlp`]'s weights as plain arrays, for the forward pass of one input without candle:
/// this loop (23 us on one thread, no faster compiled for AVX2) is slower than candle's matmul alone (18 us), but
/// starts no threads: with it, the 100-scene evaluation, whose episodes keep both cores busy, measured the blind
/// planner's step at 0.23 ms instead of 0.34 ms. The same arithmetic as [`Mlp::forward`] up to the order of the
/// sums; a test holds the two together.
#[derive(Clone, Debug)]
pub struct MlpWeights {
    /// Per layer: inputs, outputs, weights (in, out) row-major, bias.
    layers: Vec<(usize, usize, Vec<f32>, Vec<f32>)>,
}

/// Outputs accumulated together in [`MlpWeights::forward`].
const BLOCK: usize = 16;

impl MlpWeights {
    /// The current weights of `mlp`.
    pub fn of(mlp: &Mlp) -> Result<Self, LearnError> {
        let layers = mlp
            .layers
            .iter()
            .map(|(w, b)| {
                let (inputs, outputs) = w.as_tensor().dims2()?;
                Ok((
                    inputs,
                    outputs,
                    w.as_tensor().flatten_all()?.to_vec1()?,
                    b.as_tensor().to_vec1()?,
                ))
            })
            .collect::<Result<_, LearnError>>()?;
        Ok(Self { layers })
    }

    /// Input length.
    pub fn inputs(&self) -> usize {
        self.layers.first().map_or(0, |l| l.0)
    }

    /// The output of one input of [`Self::inputs`] values.
    pub fn forward(&self, x: &[f32]) -> Result<Vec<f32>, LearnError> {
        if x.len() != self.inputs() {
            return Err(LearnError::Data(format!(
                "{} input values for an MLP of {}",
                x.len(),
                self.inputs()
            )));
        }
        Ok(self.forward_unchecked(x))
    }

    #[inline(always)]
    fn forward_unchecked(&self, x: &[f32]) -> Vec<f32> {
        let mut h = x.to_vec();
        let last = self.layers.len().saturating_sub(1);
        for (k, (_, outputs, w, b)) in self.layers.iter().enumerate() {
            let mut out = b.clone();
            // Blocks of outputs stay in registers while every input adds its row's slice of the block (one
            // pass over `out` per input would be bound by the stores).
            for (first, block) in out.chunks_mut(BLOCK).enumerate() {
                let first = first * BLOCK;
                let mut acc = [0.0f32; BLOCK];
                acc[..block.len()].copy_from_slice(block);
                for (v, row) in h.iter().zip(w.chunks_exact(*outputs)) {
                    for (a, w) in acc.iter_mut().zip(&row[first..first + block.len()]) {
                        *a += v * w;
                    }
                }
                block.copy_from_slice(&acc[..block.len()]);
            }
            if k < last {
                out.iter_mut().for_each(|o| *o = o.max(0.0));
            }
            h = out;
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use rand::SeedableRng;

    #[test]
    fn the_plain_forward_agrees_with_candle() {
        let mut params = ParamSet::new();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mlp = Mlp::new(&mut params, "m", &[43, 256, 256, 256, 10], &mut rng).expect("mlp");
        let x: Vec<f32> = (0..43)
            .map(|i| ((i * 37) % 19) as f32 / 9.5 - 1.0)
            .collect();
        let want: Vec<f32> = mlp
            .forward(
                &Tensor::from_slice(&x, (1, 43), &Device::Cpu).expect("x"),
                true,
            )
            .expect("candle")
            .flatten_all()
            .expect("flat")
            .to_vec1()
            .expect("vec");
        let plain = MlpWeights::of(&mlp).expect("weights");
        let got = plain.forward(&x).expect("plain");
        assert_eq!(got.len(), 10);
        for (a, b) in want.iter().zip(&got) {
            assert!((a - b).abs() < 1e-5 * (1.0 + a.abs()), "{a} vs {b}");
        }
        assert_eq!(plain.forward_unchecked(&x), got);
        assert!(plain.forward(&x[..42]).is_err());
    }
}
