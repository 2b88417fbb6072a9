//! Adam with its moments kept where a checkpoint can save them, so a resumed run continues exactly
//! (candle-nn's optimisers keep their state private).
//!
//! The update runs as one plain loop per parameter tensor: as a chain of tensor operations it took about a fifth
//! of a TQC update (eight temporaries per tensor per step).

use std::collections::HashMap;
use std::path::Path;

use candle_core::backprop::GradStore;
use candle_core::{Device, Tensor, Var};
use rayon::prelude::*;

use crate::{LearnError, ParamSet};

/// Adam (Kingma and Ba 2015) over one parameter set.
#[derive(Clone, Debug)]
pub struct Adam {
    params: ParamSet,
    first: Vec<Vec<f32>>,
    second: Vec<Vec<f32>>,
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
        let zeros: Vec<Vec<f32>> = params
            .iter()
            .map(|(_, v)| vec![0.0; v.elem_count()])
            .collect();
        Ok(Self {
            params: params.clone(),
            second: zeros.clone(),
            first: zeros,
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
        let step = self.begin_step();
        for (k, (_, var)) in self.params.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let g: Vec<f32> = g.flatten_all()?.to_vec1()?;
            let mut w: Vec<f32> = var.as_tensor().flatten_all()?.to_vec1()?;
            step.apply(&mut self.first[k], &mut self.second[k], &mut w, &g);
            var.set(&Tensor::from_vec(w, var.shape(), &Device::Cpu)?)?;
        }
        Ok(())
    }

    /// One update of every parameter from plain gradients: `params` yields each parameter's current values
    /// (updated in place, then written to the parameter) and its gradient, in the set's order.
    pub(crate) fn step_plain<'a>(
        &mut self,
        params: impl IntoIterator<Item = (&'a mut [f32], &'a [f32])>,
    ) -> Result<(), LearnError> {
        let params: Vec<_> = params.into_iter().collect();
        if params.len() != self.params.len() {
            return Err(LearnError::Data(format!(
                "{} gradients for {} parameters",
                params.len(),
                self.params.len()
            )));
        }
        for (k, ((_, var), (w, g))) in self.params.iter().zip(&params).enumerate() {
            if w.len() != var.elem_count() || g.len() != w.len() {
                return Err(LearnError::Data(format!(
                    "parameter {k} has {} values and {} gradients for {}",
                    w.len(),
                    g.len(),
                    var.elem_count()
                )));
            }
        }
        let step = self.begin_step();
        // Each tensor on its own (several at once where there are several threads).
        let vars: Vec<&Var> = self.params.iter().map(|(_, v)| v).collect();
        (self.first.par_iter_mut().zip(self.second.par_iter_mut()))
            .zip(params.into_par_iter().zip(vars))
            .try_for_each(|((m, v), ((w, g), var))| {
                step.apply(m, v, w, g);
                crate::dense::write_var(var, w)
            })
    }

    fn begin_step(&mut self) -> StepCoefficients {
        self.steps += 1;
        let t = self.steps as i32;
        let correction1 = 1.0 - self.beta1.powi(t);
        let correction2 = 1.0 - self.beta2.powi(t);
        StepCoefficients {
            step_size: (self.learning_rate / correction1) as f32,
            b1: self.beta1 as f32,
            b2: self.beta2 as f32,
            inv_c2: (1.0 / correction2) as f32,
            eps: self.eps as f32,
        }
    }

    /// The state under names with a prefix, for a checkpoint.
    pub fn named_state(&self, prefix: &str) -> Result<Vec<(String, Tensor)>, LearnError> {
        let dev = &Device::Cpu;
        let mut out = vec![(
            format!("{prefix}steps"),
            Tensor::new(&[self.steps as f64], dev)?,
        )];
        for (k, (name, var)) in self.params.iter().enumerate() {
            out.push((
                format!("{prefix}m.{name}"),
                Tensor::from_slice(&self.first[k], var.shape(), dev)?,
            ));
            out.push((
                format!("{prefix}v.{name}"),
                Tensor::from_slice(&self.second[k], var.shape(), dev)?,
            ));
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
            self.first[k] = m.flatten_all()?.to_vec1()?;
            self.second[k] = v.flatten_all()?.to_vec1()?;
        }
        Ok(())
    }
}

/// One step's bias-corrected coefficients.
struct StepCoefficients {
    step_size: f32,
    b1: f32,
    b2: f32,
    inv_c2: f32,
    eps: f32,
}

impl StepCoefficients {
    /// Adam's update of one tensor: moments `m`, `v`, values `w`, gradient `g`.
    fn apply(&self, m: &mut [f32], v: &mut [f32], w: &mut [f32], g: &[f32]) {
        let (b1, b2) = (self.b1, self.b2);
        for i in 0..w.len() {
            m[i] = b1 * m[i] + (1.0 - b1) * g[i];
            v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
            w[i] -= self.step_size * m[i] / ((v[i] * self.inv_c2).sqrt() + self.eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut params = ParamSet::new();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let x = params.uniform("x", &[3], 1.0, &mut rng).expect("param");
        let mut adam = Adam::new(&params, 0.05).expect("adam");
        for _ in 0..400 {
            let loss = (x.as_tensor() - 2.0)
                .expect("sub")
                .sqr()
                .expect("sqr")
                .sum_all()
                .expect("sum");
            adam.step(&loss.backward().expect("backward"))
                .expect("step");
        }
        let v: Vec<f32> = x.as_tensor().to_vec1().expect("values");
        assert!(v.iter().all(|x| (x - 2.0).abs() < 1e-2), "{v:?}");
    }
}
