//! Truncated Quantile Critics (Kuznetsov et al. 2020) on candle: N distributional critics of M quantiles, a
//! target built from the pooled target quantiles with the largest dropped, the quantile Huber loss (its gradient
//! written by hand, see [`crate::quantile`]), automatic entropy tuning and Polyak-averaged targets.

use std::path::Path;
use vpush_core::setting::{check, check_each, check_positive};

use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::noise::{rng_from_tensors, rng_tensors, standard_normal};
use crate::params::{load_tensors, save_tensors};
use crate::quantile::{quantile_huber, truncated_targets};
use crate::{Actor, Adam, Batch, LearnError, Mlp, ParamSet};

/// TQC's hyperparameters (the paper, then the authors' code, then sb3-contrib's defaults: docs/reference.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TqcConfig {
    /// Hidden layers of the actor and of each critic.
    pub hidden: Vec<usize>,
    /// Critics.
    pub critics: usize,
    /// Quantiles per critic.
    pub quantiles: usize,
    /// Largest target quantiles dropped per critic.
    pub dropped_per_critic: usize,
    /// Discount.
    pub gamma: f32,
    /// Polyak coefficient of the target critics.
    pub tau: f64,
    /// Minibatch size.
    pub batch: usize,
    /// Replay buffer capacity.
    pub buffer: usize,
    /// Adam learning rate of actor, critics and entropy coefficient.
    pub learning_rate: f64,
    /// Initial entropy coefficient.
    pub initial_entropy_coef: f64,
    /// Target entropy; `None` is -act_dim (SB3's "auto").
    pub target_entropy: Option<f64>,
}

impl Default for TqcConfig {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256, 256],
            critics: 2,
            quantiles: 25,
            dropped_per_critic: 2,
            gamma: 0.95,
            tau: 0.005,
            batch: 256,
            buffer: 100_000,
            learning_rate: 3e-4,
            initial_entropy_coef: 1.0,
            target_entropy: None,
        }
    }
}

impl TqcConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), LearnError> {
        check("train.tqc.hidden", self.hidden.len(), 1, 8)?;
        check_each("train.tqc.hidden", &self.hidden, 1, 4096)?;
        check("train.tqc.critics", self.critics, 1, 16)?;
        check("train.tqc.quantiles", self.quantiles, 1, 256)?;
        check(
            "train.tqc.dropped_per_critic",
            self.dropped_per_critic,
            0,
            self.quantiles - 1,
        )?;
        check("train.tqc.gamma", self.gamma, 0.0, 0.9999)?;
        check("train.tqc.tau", self.tau, 0.0, 1.0)?;
        check("train.tqc.batch", self.batch, 1, 16_384)?;
        check("train.tqc.buffer", self.buffer, 1, 2_000_000)?;
        check_positive("train.tqc.learning_rate", self.learning_rate, 1.0)?;
        check_positive(
            "train.tqc.initial_entropy_coef",
            self.initial_entropy_coef,
            1e3,
        )?;
        if let Some(target) = self.target_entropy {
            check("train.tqc.target_entropy", target, -1e3, 1e3)?;
        }
        Ok(())
    }
}

/// Losses and coefficients of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Quantile Huber loss of the critics.
    pub critic_loss: f32,
    /// Actor loss: E[alpha log pi - Q].
    pub actor_loss: f32,
    /// Entropy coefficient used in this update.
    pub entropy_coef: f32,
    /// Mean log-probability of the actor's sampled actions.
    pub log_prob: f32,
}

/// A scalar Adam for the log of the entropy coefficient.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct ScalarAdam {
    m: f64,
    v: f64,
    steps: u64,
}

/// The agent: actor, critics, target critics, optimisers and its own generator.
pub struct Tqc {
    config: TqcConfig,
    actor: Actor,
    critics: Vec<Mlp>,
    critic_params: ParamSet,
    targets: Vec<Mlp>,
    target_params: ParamSet,
    actor_opt: Adam,
    critic_opt: Adam,
    log_alpha: f64,
    alpha_opt: ScalarAdam,
    target_entropy: f64,
    rng: ChaCha8Rng,
    updates: u64,
}

impl Tqc {
    /// A fresh agent for observations of `obs_dim` and actions of `act_dim` in [-1, 1], seeded.
    pub fn new(
        config: TqcConfig,
        obs_dim: usize,
        act_dim: usize,
        seed: u64,
    ) -> Result<Self, LearnError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let actor = Actor::new(obs_dim, act_dim, &config.hidden, &mut rng)?;
        let mut sizes = vec![obs_dim + act_dim];
        sizes.extend_from_slice(&config.hidden);
        sizes.push(config.quantiles);
        let (mut critic_params, mut target_params) = (ParamSet::new(), ParamSet::new());
        let mut critics = Vec::with_capacity(config.critics);
        let mut targets = Vec::with_capacity(config.critics);
        for n in 0..config.critics {
            critics.push(Mlp::new(
                &mut critic_params,
                &format!("critic{n}"),
                &sizes,
                &mut rng,
            )?);
            targets.push(Mlp::new(
                &mut target_params,
                &format!("critic{n}"),
                &sizes,
                &mut rng,
            )?);
        }
        target_params.copy_from(&critic_params)?;
        let actor_opt = Adam::new(actor.params(), config.learning_rate)?;
        let critic_opt = Adam::new(&critic_params, config.learning_rate)?;
        Ok(Self {
            target_entropy: config.target_entropy.unwrap_or(-(act_dim as f64)),
            log_alpha: config.initial_entropy_coef.ln(),
            alpha_opt: ScalarAdam {
                m: 0.0,
                v: 0.0,
                steps: 0,
            },
            config,
            actor,
            critics,
            critic_params,
            targets,
            target_params,
            actor_opt,
            critic_opt,
            rng,
            updates: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TqcConfig {
        &self.config
    }

    /// The actor.
    pub fn actor(&self) -> &Actor {
        &self.actor
    }

    /// Gradient updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The current entropy coefficient.
    pub fn entropy_coef(&self) -> f64 {
        self.log_alpha.exp()
    }

    /// The pooled quantiles (batch, critics x quantiles) of `nets` at (obs, action).
    fn quantiles(nets: &[Mlp], input: &Tensor, frozen: bool) -> Result<Tensor, LearnError> {
        let per_net = nets
            .iter()
            .map(|net| net.forward(input, frozen))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Tensor::cat(&per_net, 1)?)
    }

    /// One gradient step of entropy coefficient, critics and actor on a minibatch, then the target update.
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, LearnError> {
        let dev = &Device::Cpu;
        let (b, o, a) = (batch.len, self.actor.obs_dim(), self.actor.act_dim());
        let (n, m) = (self.config.critics, self.config.quantiles);
        if b == 0 || batch.obs.len() != b * o || batch.actions.len() != b * a {
            return Err(LearnError::Data("minibatch of the wrong shape".into()));
        }
        let obs = Tensor::from_slice(&batch.obs, (b, o), dev)?;
        let actions = Tensor::from_slice(&batch.actions, (b, a), dev)?;
        let next_obs = Tensor::from_slice(&batch.next_obs, (b, o), dev)?;

        // The actor's actions for the current states, kept for the actor loss below.
        let noise = Tensor::from_vec(standard_normal(&mut self.rng, b * a), (b, a), dev)?;
        let (pi_actions, pi_log_prob) = self.actor.sample(&obs, &noise, false)?;
        let log_prob: Vec<f32> = pi_log_prob.to_vec1()?;
        let mean_log_prob = log_prob.iter().map(|v| f64::from(*v)).sum::<f64>() / b as f64;

        // Entropy coefficient: loss -log_alpha (log_pi + target), so the gradient is -(mean log_pi + target).
        let alpha = self.log_alpha.exp();
        self.step_log_alpha(-(mean_log_prob + self.target_entropy));

        // The truncated distributional target, outside autodiff.
        let next_noise = Tensor::from_vec(standard_normal(&mut self.rng, b * a), (b, a), dev)?;
        let (next_actions, next_log_prob) = self.actor.sample(&next_obs, &next_noise, true)?;
        let next_log_prob: Vec<f32> = next_log_prob.to_vec1()?;
        let next_input = Tensor::cat(&[&next_obs, &next_actions], 1)?;
        let pooled: Vec<f32> = Self::quantiles(&self.targets, &next_input, true)?
            .flatten_all()?
            .to_vec1()?;
        let mut targets = truncated_targets(&pooled, b, self.config.dropped_per_critic * n);
        let atoms = targets.len() / b;
        for (s, row) in targets.chunks_mut(atoms).enumerate() {
            let keep = self.config.gamma * (1.0 - batch.terminated[s]);
            let entropy = alpha as f32 * next_log_prob[s];
            for t in row {
                *t = batch.rewards[s] + keep * (*t - entropy);
            }
        }

        // Critics: backpropagate sum(current * dL/dcurrent) with the hand-written gradient.
        let input = Tensor::cat(&[&obs, &actions], 1)?;
        let current = Self::quantiles(&self.critics, &input, false)?;
        let current_values: Vec<f32> = current.flatten_all()?.to_vec1()?;
        let (critic_loss, grad) = quantile_huber(&current_values, &targets, b, m);
        let surrogate = (current * Tensor::from_vec(grad, (b, n * m), dev)?)?.sum_all()?;
        self.critic_opt.step(&surrogate.backward()?)?;

        // Actor: E[alpha log pi - mean Q], the critics frozen (their new weights, as in sb3-contrib).
        let pi_input = Tensor::cat(&[&obs, &pi_actions], 1)?;
        let q = Self::quantiles(&self.critics, &pi_input, true)?.mean(1)?;
        let actor_loss = ((pi_log_prob * alpha)? - q)?.mean_all()?;
        let actor_loss_value: f32 = actor_loss.to_scalar()?;
        self.actor_opt.step(&actor_loss.backward()?)?;

        self.target_params
            .blend_from(&self.critic_params, self.config.tau)?;
        self.updates += 1;
        Ok(UpdateStats {
            critic_loss,
            actor_loss: actor_loss_value,
            entropy_coef: alpha as f32,
            log_prob: mean_log_prob as f32,
        })
    }

    fn step_log_alpha(&mut self, grad: f64) {
        let (b1, b2, eps) = (0.9, 0.999, 1e-8);
        let s = &mut self.alpha_opt;
        s.steps += 1;
        s.m = b1 * s.m + (1.0 - b1) * grad;
        s.v = b2 * s.v + (1.0 - b2) * grad * grad;
        let t = s.steps as i32;
        let m_hat = s.m / (1.0 - b1.powi(t));
        let v_hat = s.v / (1.0 - b2.powi(t));
        self.log_alpha -= self.config.learning_rate * m_hat / (v_hat.sqrt() + eps);
    }

    /// Saves everything needed to continue exactly: weights, targets, optimiser moments, entropy coefficient
    /// and the generator, in one safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        let dev = &Device::Cpu;
        let mut tensors = self.actor.params().named_tensors("actor.");
        tensors.extend(self.critic_params.named_tensors("critic."));
        tensors.extend(self.target_params.named_tensors("target."));
        tensors.extend(self.actor_opt.named_state("adam_actor.")?);
        tensors.extend(self.critic_opt.named_state("adam_critic.")?);
        let s = &self.alpha_opt;
        tensors.push((
            "alpha".into(),
            Tensor::new(&[self.log_alpha, s.m, s.v, s.steps as f64], dev)?,
        ));
        tensors.extend(rng_tensors(&self.rng, "rng.")?);
        tensors.push(("updates".into(), Tensor::new(&[self.updates as i64], dev)?));
        save_tensors(tensors, path)
    }

    /// Restores an agent saved by [`Self::save`] into this one (same configuration and sizes).
    pub fn load(&mut self, path: &Path) -> Result<(), LearnError> {
        let t = load_tensors(path)?;
        self.actor.params().assign_from(&t, "actor.", path)?;
        self.critic_params.assign_from(&t, "critic.", path)?;
        self.target_params.assign_from(&t, "target.", path)?;
        self.actor_opt.restore(&t, "adam_actor.", path)?;
        self.critic_opt.restore(&t, "adam_critic.", path)?;
        let get = |k: &str| {
            t.get(k)
                .ok_or_else(|| LearnError::checkpoint(path, format!("no tensor '{k}'")))
        };
        let alpha = get("alpha")?.to_vec1::<f64>()?;
        let updates = get("updates")?.to_vec1::<i64>()?;
        let ([log_alpha, m, v, steps], [updates]) = (alpha.as_slice(), updates.as_slice()) else {
            return Err(LearnError::checkpoint(path, "malformed agent state"));
        };
        self.log_alpha = *log_alpha;
        self.alpha_opt = ScalarAdam {
            m: *m,
            v: *v,
            steps: *steps as u64,
        };
        self.rng = rng_from_tensors(&t, "rng.", path)?;
        self.updates = *updates as u64;
        Ok(())
    }
}
