//! Truncated Quantile Critics (Kuznetsov et al. 2020) on candle: N distributional critics of M quantiles, a
//! target built from the pooled target quantiles with the largest dropped, the quantile Huber loss (its gradient
//! written by hand, see [`crate::quantile`]), automatic entropy tuning and Polyak-averaged targets.

use std::path::Path;
use vpush_core::setting::{check, check_each, check_positive};

use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::actor::SquashedSample;
use crate::dense::{candle_parallelism, write_var, DenseGrads, DenseNet, DensePass};
use crate::noise::{rng_from_tensors, rng_tensors, standard_normal};
use crate::params::{load_tensors, save_tensors};
use crate::quantile::{quantile_huber, truncated_targets};
use crate::{Actor, Adam, Batch, LearnError, Mlp, ParamSet};
use gemm::Parallelism;
use rayon::prelude::*;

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
    scratch: UpdateScratch,
}

/// The update's plain copies of the networks (read from the parameters, and each step writes both) and its
/// buffers, kept from update to update.
#[derive(Default)]
struct UpdateScratch {
    actor: DenseNet,
    critics: Vec<DenseNet>,
    targets: Vec<DenseNet>,
    actor_pass: DensePass,
    next_pass: DensePass,
    passes: Vec<DensePass>,
    sample: SquashedSample,
    next_sample: SquashedSample,
    input: Vec<f32>,
    pooled: Vec<f32>,
    grads: Vec<DenseGrads>,
    actor_grads: DenseGrads,
    grad_out: Vec<f32>,
    grad_outs: Vec<Vec<f32>>,
    input_grads: Vec<Vec<f32>>,
    input_grad_sum: Vec<f32>,
}

/// `[left | right]` row by row (candle's `cat` along the columns).
fn join_columns(
    left: &[f32],
    left_cols: usize,
    right: &[f32],
    right_cols: usize,
    out: &mut Vec<f32>,
) {
    out.clear();
    for (l, r) in left
        .chunks_exact(left_cols)
        .zip(right.chunks_exact(right_cols))
    {
        out.extend_from_slice(l);
        out.extend_from_slice(r);
    }
}

/// How each of `nets` networks run at once splits its products: the nets take a thread each, and their products
/// split only over the threads left (the results are the same either way: gemm sums each element alike).
fn per_net_parallelism(nets: usize, par: Parallelism) -> Parallelism {
    if rayon::current_num_threads() > nets {
        par
    } else {
        Parallelism::None
    }
}

/// The pooled quantiles (batch, nets x quantiles) of `nets` at `input`, each net's pass kept in `passes`.
fn pool(
    nets: &[DenseNet],
    input: &[f32],
    rows: usize,
    passes: &mut Vec<DensePass>,
    pooled: &mut Vec<f32>,
    par: Parallelism,
) -> Result<(), LearnError> {
    passes.resize_with(nets.len(), DensePass::default);
    let inner = per_net_parallelism(nets.len(), par);
    nets.par_iter()
        .zip(passes.par_iter_mut())
        .try_for_each(|(net, pass)| net.forward(input, rows, pass, inner))?;
    pooled.clear();
    for i in 0..rows {
        for pass in passes.iter() {
            let out = pass.output();
            let width = out.len() / rows;
            pooled.extend_from_slice(&out[i * width..(i + 1) * width]);
        }
    }
    Ok(())
}

/// Polyak averaging of the targets toward the critics, `(1 - tau) target + tau critic` with candle's
/// operations ([`ParamSet::blend_from`]), in the plain copies and the parameters.
fn polyak(
    targets: &mut [DenseNet],
    critics: &[DenseNet],
    target_nets: &[Mlp],
    tau: f64,
) -> Result<(), LearnError> {
    let (keep, take) = ((1.0 - tau) as f32, tau as f32);
    let mut tensors = Vec::new();
    for ((target, critic), net) in targets.iter_mut().zip(critics).zip(target_nets) {
        for ((t, c), (w, b)) in target
            .layers
            .iter_mut()
            .zip(&critic.layers)
            .zip(net.layers())
        {
            tensors.push((&mut t.weight, &c.weight, w));
            tensors.push((&mut t.bias, &c.bias, b));
        }
    }
    // Each tensor on its own (several at once where there are several threads).
    tensors.into_par_iter().try_for_each(|(values, from, var)| {
        for (v, c) in values.iter_mut().zip(from) {
            *v = (*v * keep + 0.0) + (c * take + 0.0);
        }
        write_var(var, values)
    })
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
            scratch: UpdateScratch::default(),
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

    /// One gradient step of entropy coefficient, critics and actor on a minibatch, then the target update.
    ///
    /// The passes run on plain arrays (the crate's `dense` module) and give what candle's autodiff of the same losses gives,
    /// bit for bit (a test holds the two together).
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, LearnError> {
        let (b, o, a) = (batch.len, self.actor.obs_dim(), self.actor.act_dim());
        if b == 0
            || batch.obs.len() != b * o
            || batch.actions.len() != b * a
            || batch.next_obs.len() != b * o
            || batch.rewards.len() != b
            || batch.terminated.len() != b
        {
            return Err(LearnError::Data("minibatch of the wrong shape".into()));
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let stats = self.update_in(batch, &mut scratch);
        self.scratch = scratch;
        stats
    }

    fn update_in(
        &mut self,
        batch: &Batch,
        s: &mut UpdateScratch,
    ) -> Result<UpdateStats, LearnError> {
        let (b, a) = (batch.len, self.actor.act_dim());
        let par = candle_parallelism();
        // The copies are read at every update (3 MB; not timed apart, within the update figures): the parameters are public
        // through `actor()`, and a load or a caller may have changed them.
        s.critics.resize_with(self.critics.len(), DenseNet::default);
        s.targets.resize_with(self.targets.len(), DenseNet::default);
        let copies = std::iter::once(&mut s.actor)
            .chain(s.critics.iter_mut())
            .chain(s.targets.iter_mut());
        let nets = std::iter::once(self.actor.net())
            .chain(&self.critics)
            .chain(&self.targets);
        let pairs: Vec<(&mut DenseNet, &Mlp)> = copies.zip(nets).collect();
        pairs
            .into_par_iter()
            .try_for_each(|(plain, net)| plain.read(net))?;
        // The actor's actions for the current states (kept for the actor loss below) and the next states (for
        // the target), the two passes at once.
        let noise = standard_normal(&mut self.rng, b * a);
        let next_noise = standard_normal(&mut self.rng, b * a);
        let (actor, actor_pass, next_pass) = (&s.actor, &mut s.actor_pass, &mut s.next_pass);
        let (now, next) = rayon::join(
            || actor.forward(&batch.obs, b, actor_pass, par),
            || actor.forward(&batch.next_obs, b, next_pass, par),
        );
        now?;
        next?;
        s.sample.draw(s.actor_pass.output(), &noise, b, a);
        s.next_sample.draw(s.next_pass.output(), &next_noise, b, a);
        let mean_log_prob = s.sample.log_prob.iter().map(|v| f64::from(*v)).sum::<f64>() / b as f64;

        // Entropy coefficient: loss -log_alpha (log_pi + target), so the gradient is -(mean log_pi + target).
        let alpha = self.log_alpha.exp();
        self.step_log_alpha(-(mean_log_prob + self.target_entropy));

        let targets = self.distributional_targets(batch, alpha, s, par)?;
        let critic_loss = self.critic_step(batch, &targets, s, par)?;
        let actor_loss = self.actor_step(batch, alpha, &noise, s, par)?;
        polyak(&mut s.targets, &s.critics, &self.targets, self.config.tau)?;
        self.updates += 1;
        Ok(UpdateStats {
            critic_loss,
            actor_loss,
            entropy_coef: alpha as f32,
            log_prob: mean_log_prob as f32,
        })
    }

    /// The truncated distributional target of each sample, outside autodiff, from the next states' sample.
    fn distributional_targets(
        &self,
        batch: &Batch,
        alpha: f64,
        s: &mut UpdateScratch,
        par: Parallelism,
    ) -> Result<Vec<f32>, LearnError> {
        let (b, o, a) = (batch.len, self.actor.obs_dim(), self.actor.act_dim());
        join_columns(&batch.next_obs, o, &s.next_sample.actions, a, &mut s.input);
        pool(&s.targets, &s.input, b, &mut s.passes, &mut s.pooled, par)?;
        let n = self.config.critics;
        let mut targets = truncated_targets(&s.pooled, b, self.config.dropped_per_critic * n);
        let atoms = targets.len() / b;
        for (i, row) in targets.chunks_mut(atoms).enumerate() {
            let keep = self.config.gamma * (1.0 - batch.terminated[i]);
            let entropy = alpha as f32 * s.next_sample.log_prob[i];
            for t in row {
                *t = batch.rewards[i] + keep * (*t - entropy);
            }
        }
        Ok(targets)
    }

    /// The critics' step on the quantile Huber loss (its gradient written by hand); returns the loss.
    fn critic_step(
        &mut self,
        batch: &Batch,
        targets: &[f32],
        s: &mut UpdateScratch,
        par: Parallelism,
    ) -> Result<f32, LearnError> {
        let (b, o, a) = (batch.len, self.actor.obs_dim(), self.actor.act_dim());
        let (n, m) = (self.config.critics, self.config.quantiles);
        join_columns(&batch.obs, o, &batch.actions, a, &mut s.input);
        pool(&s.critics, &s.input, b, &mut s.passes, &mut s.pooled, par)?;
        let (critic_loss, grad) = quantile_huber(&s.pooled, targets, b, m);
        s.grads.resize_with(n, DenseGrads::default);
        s.grad_outs.resize_with(n, Vec::new);
        let (input, inner) = (&s.input, per_net_parallelism(n, par));
        (s.critics.par_iter().zip(s.passes.par_iter_mut()))
            .zip(s.grads.par_iter_mut().zip(s.grad_outs.par_iter_mut()))
            .enumerate()
            .try_for_each(|(c, ((net, pass), (grads, grad_out)))| {
                // The gradient of sum(current * grad) at critic c's output, through candle's product and slice.
                grad_out.clear();
                grad_out.extend(
                    grad.chunks_exact(n * m)
                        .flat_map(|row| &row[c * m..(c + 1) * m])
                        .map(|g| 0.0 + (0.0 + 1.0 * g)),
                );
                net.backward(input, pass, grad_out, Some(grads), None, inner)
            })?;
        let params = s.critics.iter_mut().zip(&s.grads).flat_map(|(net, g)| {
            net.layers.iter_mut().zip(&g.layers).flat_map(|(l, g)| {
                [
                    (&mut l.weight[..], &g.weight[..]),
                    (&mut l.bias[..], &g.bias[..]),
                ]
            })
        });
        self.critic_opt.step_plain(params)?;
        Ok(critic_loss)
    }

    /// The actor's step on E[alpha log pi - mean Q], the critics frozen (their new weights, as in sb3-contrib);
    /// returns the loss.
    fn actor_step(
        &mut self,
        batch: &Batch,
        alpha: f64,
        noise: &[f32],
        s: &mut UpdateScratch,
        par: Parallelism,
    ) -> Result<f32, LearnError> {
        let (b, o, a) = (batch.len, self.actor.obs_dim(), self.actor.act_dim());
        let (n, m) = (self.config.critics, self.config.quantiles);
        let dev = &Device::Cpu;
        join_columns(&batch.obs, o, &s.sample.actions, a, &mut s.input);
        pool(&s.critics, &s.input, b, &mut s.passes, &mut s.pooled, par)?;
        // The means over the pooled quantiles and over the batch, summed by candle (its order of additions).
        let q_sums: Vec<f32> = Tensor::from_slice(&s.pooled, (b, n * m), dev)?
            .sum(1)?
            .to_vec1()?;
        let (alpha32, q_scale) = (alpha as f32, (1.0 / (n * m) as f64) as f32);
        let terms: Vec<f32> = (s.sample.log_prob.iter().zip(&q_sums))
            .map(|(lp, q)| (lp * alpha32 + 0.0) - (q * q_scale + 0.0))
            .collect();
        let batch_scale = (1.0 / b as f64) as f32;
        let loss = Tensor::from_vec(terms, b, dev)?
            .sum_all()?
            .to_scalar::<f32>()?
            * batch_scale
            + 0.0;

        // Its gradient, as candle's backward pass accumulates it: the same value for every sample.
        let g_term = 0.0 + (1.0 * batch_scale + 0.0);
        let g_log_prob = vec![0.0 + (g_term * alpha32 + 0.0); b];
        s.grad_out.clear();
        s.grad_out
            .resize(b * m, 0.0 + (0.0 + ((0.0 - g_term) * q_scale + 0.0)));
        s.input_grads.resize_with(n, Vec::new);
        let (input, grad_out) = (&s.input, &s.grad_out);
        let inner = per_net_parallelism(n, par);
        (s.critics.par_iter().zip(s.passes.par_iter_mut()))
            .zip(s.input_grads.par_iter_mut())
            .try_for_each(|((net, pass), input_grad)| {
                net.backward(input, pass, grad_out, None, Some(input_grad), inner)
            })?;
        // The critics' input gradients add up in candle's order: the last critic first.
        s.input_grad_sum.clear();
        for (c, g) in s.input_grads.iter().enumerate().rev() {
            if c + 1 == n {
                s.input_grad_sum.extend(g.iter().map(|g| 0.0 + g));
            } else {
                s.input_grad_sum
                    .iter_mut()
                    .zip(g)
                    .for_each(|(t, g)| *t += g);
            }
        }
        let grad_actions: Vec<f32> = s
            .input_grad_sum
            .chunks_exact(o + a)
            .flat_map(|row| row[o..].iter().map(|g| 0.0 + g))
            .collect();
        let mut grad_out = std::mem::take(&mut s.grad_out);
        s.sample
            .backward(noise, &g_log_prob, &grad_actions, &mut grad_out);
        let grads = Some(&mut s.actor_grads);
        s.actor
            .backward(&batch.obs, &mut s.actor_pass, &grad_out, grads, None, par)?;
        s.grad_out = grad_out;
        let params = s
            .actor
            .layers
            .iter_mut()
            .zip(&s.actor_grads.layers)
            .flat_map(|(l, g)| {
                [
                    (&mut l.weight[..], &g.weight[..]),
                    (&mut l.bias[..], &g.bias[..]),
                ]
            });
        self.actor_opt.step_plain(params)?;
        Ok(loss)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The update as it was written on candle's autodiff: the reference the plain passes must equal.
    fn update_with_candle(agent: &mut Tqc, batch: &Batch) -> Result<UpdateStats, LearnError> {
        let quantiles =
            |nets: &[Mlp], input: &Tensor, frozen: bool| -> Result<Tensor, LearnError> {
                let per_net = nets
                    .iter()
                    .map(|net| net.forward(input, frozen))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(Tensor::cat(&per_net, 1)?)
            };
        let dev = &Device::Cpu;
        let (b, o, a) = (batch.len, agent.actor.obs_dim(), agent.actor.act_dim());
        let (n, m) = (agent.config.critics, agent.config.quantiles);
        let obs = Tensor::from_slice(&batch.obs, (b, o), dev)?;
        let actions = Tensor::from_slice(&batch.actions, (b, a), dev)?;
        let next_obs = Tensor::from_slice(&batch.next_obs, (b, o), dev)?;
        let noise = Tensor::from_vec(standard_normal(&mut agent.rng, b * a), (b, a), dev)?;
        let (pi_actions, pi_log_prob) = agent.actor.sample(&obs, &noise, false)?;
        let log_prob: Vec<f32> = pi_log_prob.to_vec1()?;
        let mean_log_prob = log_prob.iter().map(|v| f64::from(*v)).sum::<f64>() / b as f64;
        let alpha = agent.log_alpha.exp();
        agent.step_log_alpha(-(mean_log_prob + agent.target_entropy));
        let next_noise = Tensor::from_vec(standard_normal(&mut agent.rng, b * a), (b, a), dev)?;
        let (next_actions, next_log_prob) = agent.actor.sample(&next_obs, &next_noise, true)?;
        let next_log_prob: Vec<f32> = next_log_prob.to_vec1()?;
        let next_input = Tensor::cat(&[&next_obs, &next_actions], 1)?;
        let pooled: Vec<f32> = quantiles(&agent.targets, &next_input, true)?
            .flatten_all()?
            .to_vec1()?;
        let mut targets = truncated_targets(&pooled, b, agent.config.dropped_per_critic * n);
        let atoms = targets.len() / b;
        for (i, row) in targets.chunks_mut(atoms).enumerate() {
            let keep = agent.config.gamma * (1.0 - batch.terminated[i]);
            let entropy = alpha as f32 * next_log_prob[i];
            for t in row {
                *t = batch.rewards[i] + keep * (*t - entropy);
            }
        }
        let input = Tensor::cat(&[&obs, &actions], 1)?;
        let current = quantiles(&agent.critics, &input, false)?;
        let current_values: Vec<f32> = current.flatten_all()?.to_vec1()?;
        let (critic_loss, grad) = quantile_huber(&current_values, &targets, b, m);
        let surrogate = (current * Tensor::from_vec(grad, (b, n * m), dev)?)?.sum_all()?;
        agent.critic_opt.step(&surrogate.backward()?)?;
        let pi_input = Tensor::cat(&[&obs, &pi_actions], 1)?;
        let q = quantiles(&agent.critics, &pi_input, true)?.mean(1)?;
        let actor_loss = ((pi_log_prob * alpha)? - q)?.mean_all()?;
        let actor_loss_value: f32 = actor_loss.to_scalar()?;
        agent.actor_opt.step(&actor_loss.backward()?)?;
        agent
            .target_params
            .blend_from(&agent.critic_params, agent.config.tau)?;
        agent.updates += 1;
        Ok(UpdateStats {
            critic_loss,
            actor_loss: actor_loss_value,
            entropy_coef: alpha as f32,
            log_prob: mean_log_prob as f32,
        })
    }

    fn random_batch(rng: &mut ChaCha8Rng, len: usize, obs: usize, act: usize) -> Batch {
        use rand::Rng;
        let mut values = |n: usize, scale: f32| -> Vec<f32> {
            (0..n).map(|_| rng.random_range(-scale..scale)).collect()
        };
        let terminated = (0..len).map(|i| f32::from(u8::from(i % 7 == 3))).collect();
        Batch {
            len,
            obs: values(len * obs, 2.0),
            actions: values(len * act, 1.0),
            rewards: values(len, 3.0),
            next_obs: values(len * obs, 2.0),
            terminated,
        }
    }

    /// Every parameter, optimiser moment and the generator's state, as bits.
    fn state_bits(agent: &Tqc) -> Vec<(String, Vec<u32>)> {
        let mut tensors = agent.actor.params().named_tensors("actor.");
        tensors.extend(agent.critic_params.named_tensors("critic."));
        tensors.extend(agent.target_params.named_tensors("target."));
        tensors.extend(agent.actor_opt.named_state("adam_actor.").expect("state"));
        tensors.extend(agent.critic_opt.named_state("adam_critic.").expect("state"));
        let mut bits: Vec<(String, Vec<u32>)> = tensors
            .into_iter()
            .filter(|(_, t)| t.dtype() == candle_core::DType::F32)
            .map(|(name, t)| {
                let values: Vec<f32> = t.flatten_all().expect("flat").to_vec1().expect("values");
                (name, values.iter().map(|v| v.to_bits()).collect())
            })
            .collect();
        bits.push((
            "alpha".into(),
            vec![
                agent.log_alpha.to_bits() as u32,
                (agent.log_alpha.to_bits() >> 32) as u32,
            ],
        ));
        bits.push(("rng".into(), vec![agent.rng.get_word_pos() as u32]));
        bits
    }

    fn assert_plain_updates_equal_candle(
        config: TqcConfig,
        obs: usize,
        act: usize,
        updates: usize,
    ) {
        let mut plain = Tqc::new(config.clone(), obs, act, 11).expect("agent");
        let mut reference = Tqc::new(config.clone(), obs, act, 11).expect("agent");
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for k in 0..updates {
            let batch = random_batch(&mut rng, config.batch, obs, act);
            let got = plain.update(&batch).expect("plain update");
            let want = update_with_candle(&mut reference, &batch).expect("candle update");
            let bits = |s: &UpdateStats| {
                [s.critic_loss, s.actor_loss, s.entropy_coef, s.log_prob].map(f32::to_bits)
            };
            assert_eq!(
                bits(&got),
                bits(&want),
                "update {k}: {got:?} against {want:?}"
            );
            for ((name, a), (_, b)) in state_bits(&plain).iter().zip(&state_bits(&reference)) {
                let first = a.iter().zip(b).position(|(x, y)| x != y);
                assert!(
                    first.is_none() && a.len() == b.len(),
                    "update {k}: {name} differs first at {first:?}"
                );
            }
        }
    }

    #[test]
    fn plain_updates_are_candles_autodiff_bit_for_bit() {
        // The shipped shape: 43 observation values, 5 actions, {256, 256, 256}, 2 critics of 25 quantiles. A
        // small entropy coefficient keeps the critics' part of the actor's gradient from drowning in the
        // log-probability's, so a change in its last bits shows.
        let config = TqcConfig {
            batch: 64,
            initial_entropy_coef: 1e-3,
            ..TqcConfig::default()
        };
        assert_plain_updates_equal_candle(config, 43, 5, 4);
    }

    #[test]
    fn plain_updates_of_three_critics_sum_their_input_gradients_in_candles_order() {
        let config = TqcConfig {
            hidden: vec![32, 24],
            critics: 3,
            quantiles: 13,
            batch: 40,
            initial_entropy_coef: 1e-3,
            ..TqcConfig::default()
        };
        assert_plain_updates_equal_candle(config, 7, 2, 6);
    }

    #[test]
    fn a_loaded_agent_updates_from_the_loaded_weights() {
        let config = TqcConfig {
            hidden: vec![16],
            batch: 8,
            ..TqcConfig::default()
        };
        let dir = std::env::temp_dir().join(format!("vpush-tqc-sync-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("agent.safetensors");
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut trained = Tqc::new(config.clone(), 3, 2, 1).expect("agent");
        let mut fresh = Tqc::new(config.clone(), 3, 2, 1).expect("agent");
        let first = random_batch(&mut rng, 8, 3, 2);
        trained.update(&first).expect("update");
        fresh.update(&first).expect("update");
        for _ in 0..3 {
            trained
                .update(&random_batch(&mut rng, 8, 3, 2))
                .expect("update");
        }
        trained.save(&path).expect("save");
        fresh.load(&path).expect("load");
        let next = random_batch(&mut rng, 8, 3, 2);
        let (a, b) = (
            trained.update(&next).expect("update"),
            fresh.update(&next).expect("update"),
        );
        assert_eq!(a, b);
        assert_eq!(state_bits(&trained), state_bits(&fresh));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn weights_set_through_the_actor_are_the_ones_updated() {
        let config = TqcConfig {
            hidden: vec![16],
            batch: 8,
            ..TqcConfig::default()
        };
        let dir = std::env::temp_dir().join(format!("vpush-tqc-actor-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("actor.safetensors");
        Tqc::new(config.clone(), 3, 2, 77)
            .expect("agent")
            .actor()
            .save(&path)
            .expect("save");
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut plain = Tqc::new(config.clone(), 3, 2, 1).expect("agent");
        let mut reference = Tqc::new(config, 3, 2, 1).expect("agent");
        let first = random_batch(&mut rng, 8, 3, 2);
        plain.update(&first).expect("update");
        update_with_candle(&mut reference, &first).expect("update");
        plain.actor().load_weights(&path).expect("load");
        reference.actor().load_weights(&path).expect("load");
        let next = random_batch(&mut rng, 8, 3, 2);
        let got = plain.update(&next).expect("update");
        let want = update_with_candle(&mut reference, &next).expect("update");
        assert_eq!(got, want);
        assert_eq!(state_bits(&plain), state_bits(&reference));
        std::fs::remove_dir_all(&dir).ok();
    }
}
