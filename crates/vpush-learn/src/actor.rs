//! The TQC actor: a tanh-squashed diagonal Gaussian over the normalised action box.

use std::path::Path;

use candle_core::{Device, Tensor, D};
use rand_chacha::ChaCha8Rng;

use crate::params::{load_tensors, save_tensors};
use crate::{LearnError, Mlp, MlpWeights, ParamSet};

/// Bounds of the log standard deviation (as in SB3).
const LOG_STD_RANGE: (f64, f64) = (-20.0, 2.0);
/// Keeps ln(1 - tanh^2) finite at the box's edges (SB3's epsilon).
const SQUASH_EPS: f64 = 1e-6;

/// The policy network: mean and log standard deviation from an observation.
#[derive(Clone, Debug)]
pub struct Actor {
    net: Mlp,
    params: ParamSet,
    obs_dim: usize,
    act_dim: usize,
}

impl Actor {
    /// A fresh actor `obs_dim -> hidden... -> 2 act_dim`.
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        let mut params = ParamSet::new();
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(2 * act_dim);
        let net = Mlp::new(&mut params, "actor", &sizes, rng)?;
        Ok(Self {
            net,
            params,
            obs_dim,
            act_dim,
        })
    }

    /// Its parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action length.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    fn distribution(&self, obs: &Tensor, frozen: bool) -> Result<(Tensor, Tensor), LearnError> {
        let out = self.net.forward(obs, frozen)?;
        let mean = out.narrow(D::Minus1, 0, self.act_dim)?;
        let log_std = out
            .narrow(D::Minus1, self.act_dim, self.act_dim)?
            .clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1)?;
        Ok((mean, log_std))
    }

    /// Reparameterised sample for standard-normal `noise` (batch, act_dim): the squashed action and its
    /// log-probability (batch). With `frozen`, no gradient reaches the weights.
    pub fn sample(
        &self,
        obs: &Tensor,
        noise: &Tensor,
        frozen: bool,
    ) -> Result<(Tensor, Tensor), LearnError> {
        let (mean, log_std) = self.distribution(obs, frozen)?;
        let pre_tanh = (&mean + (log_std.exp()? * noise)?)?;
        let action = pre_tanh.tanh()?;
        let gaussian = ((noise.sqr()? * -0.5)? - &log_std)?
            .affine(1.0, -0.5 * (std::f64::consts::TAU).ln())?
            .sum(D::Minus1)?;
        let squash = action
            .sqr()?
            .affine(-1.0, 1.0 + SQUASH_EPS)?
            .log()?
            .sum(D::Minus1)?;
        Ok((action, (gaussian - squash)?))
    }

    /// A copy of the current weights that gives [`Self::act_deterministic`] of one observation without candle
    /// (what the planner runs).
    pub fn frozen(&self) -> Result<FrozenActor, LearnError> {
        Ok(FrozenActor {
            net: MlpWeights::of(&self.net)?,
            act_dim: self.act_dim,
        })
    }

    /// The deterministic action (tanh of the mean) of each observation row.
    pub fn act_deterministic(&self, obs: &[f32]) -> Result<Vec<f32>, LearnError> {
        let rows = self.rows(obs)?;
        let x = Tensor::from_slice(obs, (rows, self.obs_dim), &Device::Cpu)?;
        let (mean, _) = self.distribution(&x, true)?;
        Ok(mean.tanh()?.flatten_all()?.to_vec1()?)
    }

    /// A stochastic action per observation row, noise from `rng`.
    pub fn act_stochastic(
        &self,
        obs: &[f32],
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<f32>, LearnError> {
        let rows = self.rows(obs)?;
        let x = Tensor::from_slice(obs, (rows, self.obs_dim), &Device::Cpu)?;
        let noise = Tensor::from_vec(
            crate::noise::standard_normal(rng, rows * self.act_dim),
            (rows, self.act_dim),
            &Device::Cpu,
        )?;
        let (action, _) = self.sample(&x, &noise, true)?;
        Ok(action.flatten_all()?.to_vec1()?)
    }

    fn rows(&self, obs: &[f32]) -> Result<usize, LearnError> {
        if obs.is_empty() || !obs.len().is_multiple_of(self.obs_dim) {
            return Err(LearnError::Data(format!(
                "{} observation values for observations of {}",
                obs.len(),
                self.obs_dim
            )));
        }
        check_finite(obs)?;
        Ok(obs.len() / self.obs_dim)
    }

    /// Saves the weights alone (what a planner needs) to a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        save_tensors(self.params.named_tensors(""), path)
    }

    /// Loads weights written by [`Self::save`] into an actor of the same shape.
    pub fn load_weights(&self, path: &Path) -> Result<(), LearnError> {
        self.params.assign_from(&load_tensors(path)?, "", path)
    }
}

/// The deterministic policy of an [`Actor`] (tanh of the mean) as a plain forward of one observation.
#[derive(Clone, Debug)]
pub struct FrozenActor {
    net: MlpWeights,
    act_dim: usize,
}

impl FrozenActor {
    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        self.net.inputs()
    }

    /// Action length.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// The action of one observation.
    pub fn act(&self, obs: &[f32]) -> Result<Vec<f32>, LearnError> {
        check_finite(obs)?;
        let out = self.net.forward(obs)?;
        Ok(out.iter().take(self.act_dim).map(|m| m.tanh()).collect())
    }
}

/// Observations must be finite: a NaN would pass through every layer into the action.
fn check_finite(obs: &[f32]) -> Result<(), LearnError> {
    if obs.iter().any(|v| !v.is_finite()) {
        return Err(LearnError::Data("observation holds NaN or infinity".into()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_frozen_actor_acts_as_the_actor_does() {
        let actor = Actor::new(43, 5, &[64, 64], &mut ChaCha8Rng::seed_from_u64(9)).expect("actor");
        let frozen = actor.frozen().expect("frozen");
        let obs: Vec<f32> = (0..43).map(|i| (i as f32 * 0.37).sin()).collect();
        let want = actor.act_deterministic(&obs).expect("candle");
        let got = frozen.act(&obs).expect("plain");
        assert_eq!(got.len(), 5);
        for (a, b) in want.iter().zip(&got) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        let mut bad = obs.clone();
        bad[3] = f32::NAN;
        assert!(frozen.act(&bad).is_err());
    }
}
