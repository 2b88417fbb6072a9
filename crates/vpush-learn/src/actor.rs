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

    /// Its network.
    pub(crate) fn net(&self) -> &Mlp {
        &self.net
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
        self.sample_of(&mean, &log_std, noise)
    }

    /// The squashed sample of a distribution (mean, clamped log standard deviation).
    fn sample_of(
        &self,
        mean: &Tensor,
        log_std: &Tensor,
        noise: &Tensor,
    ) -> Result<(Tensor, Tensor), LearnError> {
        let pre_tanh = (mean + (log_std.exp()? * noise)?)?;
        let action = pre_tanh.tanh()?;
        let gaussian = ((noise.sqr()? * -0.5)? - log_std)?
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

/// [`Actor::sample`] of a batch on plain arrays, with what its backward pass needs: per action value the raw
/// log standard deviation, its two clamps, its exponential, the action and `1 - action^2 + eps`.
#[derive(Clone, Debug, Default)]
pub(crate) struct SquashedSample {
    rows: usize,
    act_dim: usize,
    raw: Vec<f32>,
    above: Vec<f32>,
    log_std: Vec<f32>,
    std: Vec<f32>,
    /// The squashed actions (rows x act_dim).
    pub(crate) actions: Vec<f32>,
    squash: Vec<f32>,
    /// The log-probabilities (rows).
    pub(crate) log_prob: Vec<f32>,
}

/// candle's element-wise constants of [`Actor::sample`], as the f32 its `affine` and clamps convert them to.
fn sample_constants() -> (f32, f32, f32, f32) {
    (
        LOG_STD_RANGE.0 as f32,
        LOG_STD_RANGE.1 as f32,
        (-0.5 * (std::f64::consts::TAU).ln()) as f32,
        (1.0 + SQUASH_EPS) as f32,
    )
}

impl SquashedSample {
    /// The sample of `out`, the actor network's (rows x 2 act_dim) output, for standard-normal `noise`: the
    /// operations of [`Actor::sample`] in candle's order (its sums over the few action values run from the
    /// first to the last, as candle's reduction does for fewer than 16 values).
    pub(crate) fn draw(&mut self, out: &[f32], noise: &[f32], rows: usize, act_dim: usize) {
        let (lo, hi, gauss_add, squash_add) = sample_constants();
        self.rows = rows;
        self.act_dim = act_dim;
        for v in [
            &mut self.raw,
            &mut self.above,
            &mut self.log_std,
            &mut self.std,
            &mut self.actions,
            &mut self.squash,
        ] {
            v.resize(rows * act_dim, 0.0);
        }
        self.log_prob.resize(rows, 0.0);
        for i in 0..rows {
            let (mut gaussian, mut squash) = (0.0f32, 0.0f32);
            for j in 0..act_dim {
                let (e, n) = (i * act_dim + j, noise[i * act_dim + j]);
                let raw = out[i * 2 * act_dim + act_dim + j];
                let above = if raw < lo { lo } else { raw };
                let log_std = if above > hi { hi } else { above };
                let std = log_std.exp();
                let action = (out[i * 2 * act_dim + j] + std * n).tanh();
                // candle's affine(-1, ..) multiplies by -1: a negation, exactly.
                let squash_arg = -(action * action) + squash_add;
                gaussian += ((n * n) * -0.5 + 0.0 - log_std) * 1.0 + gauss_add;
                squash += squash_arg.ln();
                (self.raw[e], self.above[e], self.log_std[e]) = (raw, above, log_std);
                (self.std[e], self.actions[e], self.squash[e]) = (std, action, squash_arg);
            }
            self.log_prob[i] = gaussian - squash;
        }
    }

    /// The gradient with respect to the network's output (`grad_out`, rows x 2 act_dim) from the gradients of
    /// the log-probabilities (`grad_log_prob`, one per row) and of the actions through their other uses
    /// (`grad_actions`, rows x act_dim, accumulated as candle does): candle's backward pass of
    /// [`Actor::sample`], step for step.
    pub(crate) fn backward(
        &self,
        noise: &[f32],
        grad_log_prob: &[f32],
        grad_actions: &[f32],
        grad_out: &mut Vec<f32>,
    ) {
        let (lo, hi, _, _) = sample_constants();
        let a = self.act_dim;
        grad_out.resize(self.rows * 2 * a, 0.0);
        // candle divides a clamp's gradient by 2 where the value sits on the bound it was clamped to.
        let clamp = |kept: bool, on_bound: bool, g: f32| {
            0.0 + (f32::from(u8::from(kept)) * g) / (f32::from(u8::from(on_bound)) * 1.0 + 1.0)
        };
        for i in 0..self.rows {
            let g_gaussian = 0.0 + grad_log_prob[i];
            let g_squash = 0.0 + (0.0 - grad_log_prob[i]);
            for j in 0..a {
                let e = i * a + j;
                let action = self.actions[e];
                // The Gaussian term and the squash correction.
                let from_gaussian = 0.0 - (0.0 + (g_gaussian * 1.0 + 0.0));
                let g_squash_arg = 0.0 + (g_squash / self.squash[e]);
                let g_action_sq = 0.0 + (-g_squash_arg + 0.0);
                let from_squash = (action * g_action_sq) * 2.0 + 0.0;
                let g_action = (0.0 + grad_actions[e]) + from_squash;
                // tanh, then mean + std * noise.
                let g_pre = 0.0 - (g_action * ((action * action) * 1.0 + -1.0));
                let g_std = 0.0 + ((0.0 + g_pre) * noise[e]);
                let g_log_std = (0.0 + (g_std * self.std[e])) + from_gaussian;
                let (above, log_std) = (self.above[e], self.log_std[e]);
                let g_above = clamp(log_std == above, log_std == hi, g_log_std);
                let g_raw = clamp(above == self.raw[e], above == lo, g_above);
                grad_out[i * 2 * a + j] = (0.0 + (0.0 + g_pre)) + 0.0;
                grad_out[i * 2 * a + a + j] = (0.0 + 0.0) + g_raw;
            }
        }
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

    #[test]
    fn the_plain_sample_and_its_gradient_are_candles_at_and_beyond_the_clamps() {
        use candle_core::Var;
        let (rows, act) = (4, 3);
        // Log standard deviations below, on and above both bounds, and ordinary ones.
        let raw = [
            -25.0, -20.0, -19.5, 1.5, 2.0, 3.0, 0.25, -1.0, 0.0, -0.7, 0.9, -3.3,
        ];
        let mut out = vec![0.0f32; rows * 2 * act];
        for i in 0..rows {
            for j in 0..act {
                out[i * 2 * act + j] = (i as f32 - 1.5) * 0.7 + j as f32 * 0.3;
                out[i * 2 * act + act + j] = raw[i * act + j];
            }
        }
        let noise: Vec<f32> = (0..rows * act)
            .map(|k| (k as f32 * 1.3).sin() * 1.7)
            .collect();
        let weights: Vec<f32> = (0..rows * act).map(|k| (k as f32 * 0.9).cos()).collect();
        let dev = &Device::Cpu;
        let out_var =
            Var::from_tensor(&Tensor::from_slice(&out, (rows, 2 * act), dev).expect("out"))
                .expect("var");
        let noise_t = Tensor::from_slice(&noise, (rows, act), dev).expect("noise");
        let actor = Actor::new(2, act, &[4], &mut ChaCha8Rng::seed_from_u64(1)).expect("actor");
        let (mean, log_std) = {
            let o = out_var.as_tensor();
            let mean = o.narrow(D::Minus1, 0, act).expect("mean");
            let log_std = o
                .narrow(D::Minus1, act, act)
                .expect("std")
                .clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1)
                .expect("clamp");
            (mean, log_std)
        };
        let (actions, log_prob) = actor
            .sample_of(&mean, &log_std, &noise_t)
            .expect("candle sample");
        let weights_t = Tensor::from_slice(&weights, (rows, act), dev).expect("weights");
        let loss = ((&log_prob * 0.3).expect("scale").sum_all().expect("sum")
            + (&actions * &weights_t)
                .expect("mul")
                .sum_all()
                .expect("sum"))
        .expect("loss");
        let grads = loss.backward().expect("backward");
        let want_grad: Vec<f32> = grads
            .get(out_var.as_tensor())
            .expect("grad")
            .flatten_all()
            .expect("flat")
            .to_vec1()
            .expect("values");

        let mut plain = SquashedSample::default();
        plain.draw(&out, &noise, rows, act);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let want_actions: Vec<f32> = actions
            .flatten_all()
            .expect("flat")
            .to_vec1()
            .expect("values");
        let want_log_prob: Vec<f32> = log_prob.to_vec1().expect("values");
        assert_eq!(bits(&plain.actions), bits(&want_actions));
        assert_eq!(bits(&plain.log_prob), bits(&want_log_prob));
        let grad_log_prob = vec![0.0 + (1.0f32 * 0.3 + 0.0); rows];
        let grad_actions: Vec<f32> = weights.iter().map(|w| 1.0 * w).collect();
        let mut got_grad = Vec::new();
        plain.backward(&noise, &grad_log_prob, &grad_actions, &mut got_grad);
        assert_eq!(
            bits(&got_grad),
            bits(&want_grad),
            "{got_grad:?}\n{want_grad:?}"
        );
    }
}
