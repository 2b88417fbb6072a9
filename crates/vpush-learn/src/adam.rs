//! Adam with its moments kept in tensors that a checkpoint can save, so a resumed run continues exactly
//! (candle-nn's optimisers keep their state private).

use std::collections::HashMap;
use std::path::Path;

use candle_core::backprop::GradStore;
use candle_core::Tensor;

use crate::{LearnError, ParamSet};

/// Adam (Kingma and Ba 2015) over one parameter set.
#[derive(Clone, Debug)]
pub struct Adam {
    params: ParamSet,
    first: Vec<Tensor>,
    second: Vec<Tensor>,
    /// Learning rate.
    pub learning_rate: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    steps: u64,
}

impl Adam {
    /// Adam with betas (0.9, 0.999) and eps 1e-8 (the PyTorch defaults the reference used).
    pub fn new(params: &ParamSet, learning_rate: f64) -> Result<Self, LearnError> {
        let zeros = |v: &candle_core::Var| v.as_tensor().zeros_like();
        let first = params
            .iter()
            .map(|(_, v)| zeros(v))
            .collect::<Result<_, _>>()?;
        let second = params
            .iter()
            .map(|(_, v)| zeros(v))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            params: params.clone(),
            first,
            second,
            learning_rate,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            steps: 0,
        })
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One update from the gradients of a backward pass; parameters without a gradient stay.
    pub fn step(&mut self, grads: &GradStore) -> Result<(), LearnError> {
        self.steps += 1;
        let t = self.steps as i32;
        let correction1 = 1.0 - self.beta1.powi(t);
        let correction2 = 1.0 - self.beta2.powi(t);
        let step_size = self.learning_rate / correction1;
        for (k, (_, var)) in self.params.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            // Gradients carry the history of the backward pass; detached, the moments do not chain one step's
            // graph to the next (which kept every graph alive: memory grew without bound).
            let g = g.detach();
            let m = ((&self.first[k] * self.beta1)? + (&g * (1.0 - self.beta1))?)?.detach();
            let v = ((&self.second[k] * self.beta2)? + (g.sqr()? * (1.0 - self.beta2))?)?.detach();
            let denom = ((&v / correction2)?.sqrt()? + self.eps)?;
            let update = ((&m / &denom)? * step_size)?;
            var.set(&(var.as_tensor().detach() - update)?)?;
            self.first[k] = m;
            self.second[k] = v;
        }
        Ok(())
    }

    /// The state under names with a prefix, for a checkpoint.
    pub fn named_state(&self, prefix: &str) -> Result<Vec<(String, Tensor)>, LearnError> {
        let mut out = vec![(
            format!("{prefix}steps"),
            Tensor::new(&[self.steps as f64], &candle_core::Device::Cpu)?,
        )];
        for (k, (name, _)) in self.params.iter().enumerate() {
            out.push((format!("{prefix}m.{name}"), self.first[k].clone()));
            out.push((format!("{prefix}v.{name}"), self.second[k].clone()));
        }
        Ok(out)
    }

    /// Restores the state written by [`Self::named_state`].
    pub fn restore(
        &mut self,
        tensors: &HashMap<String, Tensor>,
        prefix: &str,
        path: &Path,
    ) -> Result<(), LearnError> {
        let get = |key: String| {
            tensors
                .get(&key)
                .cloned()
                .ok_or_else(|| LearnError::checkpoint(path, format!("no tensor '{key}'")))
        };
        let steps = get(format!("{prefix}steps"))?.to_vec1::<f64>()?;
        self.steps = steps.first().copied().unwrap_or(0.0) as u64;
        for (k, (name, var)) in self.params.iter().enumerate() {
            let (m, v) = (
                get(format!("{prefix}m.{name}"))?,
                get(format!("{prefix}v.{name}"))?,
            );
            if m.dims() != var.dims() || v.dims() != var.dims() {
                return Err(LearnError::checkpoint(
                    path,
                    format!("optimiser state of '{name}' has the wrong shape"),
                ));
            }
            self.first[k] = m;
            self.second[k] = v;
        }
        Ok(())
    }
}
