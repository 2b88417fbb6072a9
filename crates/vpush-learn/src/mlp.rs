//! A multilayer perceptron with ReLU between layers: the TQC actor and critics.

use candle_core::{Tensor, Var};
use rand_chacha::ChaCha8Rng;

use crate::{LearnError, ParamSet};

/// Linear layers with ReLU between them (none after the last).
#[derive(Clone, Debug)]
pub struct Mlp {
    layers: Vec<(Var, Var)>,
}

impl Mlp {
    /// Creates the layers `sizes[0] -> sizes[1] -> ...` in `params` under `prefix`, initialised as PyTorch does
    /// (uniform in +-1/sqrt(fan_in)).
    pub fn new(
        params: &mut ParamSet,
        prefix: &str,
        sizes: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(LearnError::InvalidConfig(format!(
                "an MLP needs at least an input and an output size, all positive: {sizes:?}"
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
