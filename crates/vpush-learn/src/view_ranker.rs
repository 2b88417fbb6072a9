//! The view ranker: a small MLP that scores each candidate of a planning step from the ray walk's scores, the
//! view-gain network's prediction and the candidate's pose, trained listwise on the self-supervised labels.
//!
//! Why a ranker on top of the walk: GMC's ray walk already reasons about occlusion along every probe ray, which
//! the view-gain network cannot; what the walk gets wrong is how to weigh its own scores (how much unknown space
//! hides, how far rays reach, which places look into the shelf best). Each step's scores are also standardised
//! within the step, because only the order of a step's candidates matters to a greedy planner. The loss is the
//! cross-entropy between the softmax of the scores and a target that puts its mass on the candidates whose true
//! gain is near the step's best (`temperature`, a share of the best gain), so training spends itself on the top
//! of each step's list, where the planner's choice is made.
//!
//! Everything runs on plain `f32` slices on one thread: 1,800 parameters do not pay for a tensor library, and a
//! fixed order of sums makes a run a function of its seed and a resumed run continue bit for bit.

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use vpush_formats::WALK_SCORES;

use crate::training::shuffle;
use crate::view_gain_train::{spearman, ViewGainExamples};
use crate::{LearnError, ViewGainPlanner};

/// Inputs per candidate: 7 map-derived values, the same standardised within the step, the pose's 5 values and
/// the step's index.
pub const RANKER_INPUTS: usize = 20;
const MAP_VALUES: usize = 7;

/// The ranker's architecture and schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RankerConfig {
    /// Units of each of the two hidden layers.
    pub hidden: usize,
    /// Width of the target around the step's best gain, as a share of it: the target weight of a candidate
    /// is exp((gain / best - 1) / temperature).
    pub temperature: f32,
    /// Adam's learning rate.
    pub learning_rate: f32,
    /// Planning steps whose gradients are summed per update.
    pub steps_per_update: usize,
    /// Passes over the training steps.
    pub epochs: usize,
    /// Seed of the initial weights and of the order of the steps.
    pub seed: u64,
    /// Probe rays across and down the image of the walk whose scores are the ranker's inputs. Finer than the
    /// candidates' own 24 x 18 of GMC: on development scenes the local gain of a 48 x 36 walk kept 0.728 of
    /// the best true gain per step against 0.617, and the ranker on a 96 x 72 walk planned 0.8 points of
    /// entropy reduction better than on 48 x 36 (docs/learning.md), at four times the walk's cost each time.
    pub walk_rays: [u32; 2],
}

impl Default for RankerConfig {
    fn default() -> Self {
        Self {
            hidden: 32,
            temperature: 0.1,
            learning_rate: 1e-3,
            steps_per_update: 8,
            epochs: 20,
            seed: 0,
            walk_rays: [96, 72],
        }
    }
}

impl RankerConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), LearnError> {
        let bad = |what: &str| Err(LearnError::InvalidConfig(format!("ranker: {what}")));
        if !(1..=1024).contains(&self.hidden) {
            return bad("hidden must be 1 to 1024");
        }
        if !(self.temperature > 0.0 && self.temperature <= 10.0) {
            return bad("temperature must be in (0, 10]");
        }
        if !(self.learning_rate > 0.0 && self.learning_rate < 1.0) {
            return bad("learning_rate must be in (0, 1)");
        }
        if !(1..=100_000).contains(&self.steps_per_update) {
            return bad("steps_per_update must be 1 to 100000");
        }
        if !(1..=10_000).contains(&self.epochs) {
            return bad("epochs must be 1 to 10000");
        }
        if !self.walk_rays.iter().all(|n| (1..=1024).contains(n)) {
            return bad("walk_rays must be 1 to 1024 each");
        }
        Ok(())
    }
}

/// Parameters of a ranker with `hidden` units per hidden layer.
fn parameter_count(hidden: usize) -> usize {
    let h = hidden;
    h * RANKER_INPUTS + h + h * h + h + h + 1
}

/// One candidate's inputs.
pub type RankerInput = [f32; RANKER_INPUTS];

/// The inputs of a step's candidates: `walk` the ray walk's scores, `predicted` the view-gain network's gains,
/// `poses` the tool-tip poses (x, y, z in metres, yaw and pitch in degrees), `step` the views taken after 3P.
pub fn ranker_inputs(
    walk: &[[f32; WALK_SCORES]],
    predicted: &[f32],
    poses: &[[f32; 5]],
    step: usize,
) -> Vec<RankerInput> {
    let n = walk.len().min(predicted.len()).min(poses.len());
    let log = |x: f32| x.max(0.0).ln_1p();
    let map_values: Vec<[f32; MAP_VALUES]> = (0..n)
        .map(|k| {
            let w = &walk[k];
            [
                log(w[0]),
                log(w[1]),
                log(w[2]),
                (0.01 + w[3].max(0.0)).ln(),
                log(w[4]),
                log(w[5]),
                log(predicted[k]),
            ]
        })
        .collect();
    let mut mean = [0.0f32; MAP_VALUES];
    let mut spread = [0.0f32; MAP_VALUES];
    for values in &map_values {
        for (m, v) in mean.iter_mut().zip(values) {
            *m += v / n.max(1) as f32;
        }
    }
    for values in &map_values {
        for j in 0..MAP_VALUES {
            spread[j] += (values[j] - mean[j]).powi(2) / n.max(1) as f32;
        }
    }
    (0..n)
        .map(|k| {
            let mut input = [0.0f32; RANKER_INPUTS];
            for j in 0..MAP_VALUES {
                input[j] = map_values[k][j];
                input[MAP_VALUES + j] = (map_values[k][j] - mean[j]) / (spread[j].sqrt() + 0.01);
            }
            let p = &poses[k];
            let pose = [p[0], p[1], p[2], p[3] / 90.0, p[4] / 90.0];
            input[2 * MAP_VALUES..2 * MAP_VALUES + 5].copy_from_slice(&pose);
            input[RANKER_INPUTS - 1] = step as f32 / 6.0;
            input
        })
        .collect()
}

/// The ranker's weights: two hidden ReLU layers and a linear score, flat in one vector (`w1`, `b1`, `w2`, `b2`,
/// `w3`, `b3`, each row-major).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ranker {
    hidden: usize,
    params: Vec<f32>,
}

/// The hidden activations of a forward pass, for the backward one.
struct Activations {
    first: Vec<f32>,
    second: Vec<f32>,
}

impl Ranker {
    /// Weights drawn uniformly in +-sqrt(6 / fan_in) (He), biases zero.
    pub fn new(config: &RankerConfig) -> Result<Self, LearnError> {
        config.validate()?;
        let h = config.hidden;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x52A4_4E4B);
        let mut params = vec![0.0f32; parameter_count(config.hidden)];
        let layers = [
            (0, h * RANKER_INPUTS, RANKER_INPUTS),
            (h * RANKER_INPUTS + h, h * h, h),
        ];
        for (start, len, fan_in) in layers {
            let bound = (6.0 / fan_in as f32).sqrt();
            for w in &mut params[start..start + len] {
                *w = rng.random_range(-bound..bound);
            }
        }
        let w3 = h * RANKER_INPUTS + h + h * h + h;
        let bound = (3.0 / h as f32).sqrt();
        for w in &mut params[w3..w3 + h] {
            *w = rng.random_range(-bound..bound);
        }
        Ok(Self { hidden: h, params })
    }

    /// The offsets of `b1`, `w2`, `b2`, `w3` and `b3`.
    fn offsets(&self) -> [usize; 5] {
        let h = self.hidden;
        let b1 = h * RANKER_INPUTS;
        [
            b1,
            b1 + h,
            b1 + h + h * h,
            b1 + 2 * h + h * h,
            b1 + 3 * h + h * h,
        ]
    }

    /// Checks that loaded weights fit their width.
    fn check(&self) -> Result<(), LearnError> {
        let expected = parameter_count(self.hidden);
        if self.hidden == 0
            || self.params.len() != expected
            || self.params.iter().any(|v| !v.is_finite())
        {
            return Err(LearnError::Data(format!(
                "ranker weights: {} values for {} hidden units (expected {expected}, all finite)",
                self.params.len(),
                self.hidden
            )));
        }
        Ok(())
    }

    fn forward_one(&self, x: &RankerInput, first: &mut [f32], second: &mut [f32]) -> f32 {
        let h = self.hidden;
        let [b1, w2, b2, w3, b3] = self.offsets();
        let p = &self.params;
        for (u, a) in first.iter_mut().enumerate() {
            let row = &p[u * RANKER_INPUTS..(u + 1) * RANKER_INPUTS];
            let z = p[b1 + u] + row.iter().zip(x).map(|(w, v)| w * v).sum::<f32>();
            *a = z.max(0.0);
        }
        for (u, a) in second.iter_mut().enumerate() {
            let row = &p[w2 + u * h..w2 + (u + 1) * h];
            let z = p[b2 + u]
                + row
                    .iter()
                    .zip(first.iter())
                    .map(|(w, v)| w * v)
                    .sum::<f32>();
            *a = z.max(0.0);
        }
        p[b3]
            + p[w3..w3 + h]
                .iter()
                .zip(second.iter())
                .map(|(w, v)| w * v)
                .sum::<f32>()
    }

    /// The score of each candidate (higher is better).
    pub fn scores(&self, inputs: &[RankerInput]) -> Vec<f32> {
        let (mut first, mut second) = (vec![0.0; self.hidden], vec![0.0; self.hidden]);
        inputs
            .iter()
            .map(|x| self.forward_one(x, &mut first, &mut second))
            .collect()
    }

    fn forward_kept(&self, inputs: &[RankerInput]) -> (Vec<f32>, Activations) {
        let h = self.hidden;
        let mut act = Activations {
            first: vec![0.0; inputs.len() * h],
            second: vec![0.0; inputs.len() * h],
        };
        let scores = inputs
            .iter()
            .enumerate()
            .map(|(k, x)| {
                let (first, second) = (
                    &mut act.first[k * h..(k + 1) * h],
                    &mut act.second[k * h..(k + 1) * h],
                );
                self.forward_one(x, first, second)
            })
            .collect();
        (scores, act)
    }

    /// Adds the gradient of the loss to `grad`, given the loss's gradient by each score.
    fn backward(
        &self,
        inputs: &[RankerInput],
        act: &Activations,
        by_score: &[f32],
        grad: &mut [f32],
    ) {
        let h = self.hidden;
        let [b1, w2, b2, w3, b3] = self.offsets();
        let p = &self.params;
        let (mut d_second, mut d_first) = (vec![0.0f32; h], vec![0.0f32; h]);
        for (k, (x, &ds)) in inputs.iter().zip(by_score).enumerate() {
            let first = &act.first[k * h..(k + 1) * h];
            let second = &act.second[k * h..(k + 1) * h];
            grad[b3] += ds;
            for u in 0..h {
                grad[w3 + u] += ds * second[u];
                d_second[u] = if second[u] > 0.0 { ds * p[w3 + u] } else { 0.0 };
            }
            d_first.fill(0.0);
            for u in 0..h {
                let d = d_second[u];
                if d == 0.0 {
                    continue;
                }
                grad[b2 + u] += d;
                for v in 0..h {
                    grad[w2 + u * h + v] += d * first[v];
                    d_first[v] += d * p[w2 + u * h + v];
                }
            }
            for u in 0..h {
                let d = if first[u] > 0.0 { d_first[u] } else { 0.0 };
                if d == 0.0 {
                    continue;
                }
                grad[b1 + u] += d;
                for (g, v) in grad[u * RANKER_INPUTS..(u + 1) * RANKER_INPUTS]
                    .iter_mut()
                    .zip(x)
                {
                    *g += d * v;
                }
            }
        }
    }

    /// The listwise loss of one step and the candidates' scores, and, when `grad` is given, the loss's gradient
    /// added there; `None` when the step has no gain to rank by.
    fn step_loss(
        &self,
        inputs: &[RankerInput],
        gains: &[f32],
        temperature: f32,
        grad: Option<&mut [f32]>,
    ) -> Option<(f32, Vec<f32>)> {
        let best = gains.iter().copied().fold(0.0f32, f32::max);
        if best <= 0.0 || inputs.is_empty() {
            return None;
        }
        let (scores, act) = self.forward_kept(inputs);
        let target = softmax(
            &gains
                .iter()
                .map(|g| (g / best - 1.0) / temperature)
                .collect::<Vec<_>>(),
        );
        let chosen = softmax(&scores);
        let loss = -target
            .iter()
            .zip(&chosen)
            .map(|(t, p)| t * p.max(1e-30).ln())
            .sum::<f32>();
        if let Some(grad) = grad {
            let by_score: Vec<f32> = chosen.iter().zip(&target).map(|(p, t)| p - t).collect();
            self.backward(inputs, &act, &by_score, grad);
        }
        Some((loss, scores))
    }
}

fn softmax(x: &[f32]) -> Vec<f32> {
    let top = x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e: Vec<f32> = x.iter().map(|v| (v - top).exp()).collect();
    let sum: f32 = e.iter().sum();
    e.iter().map(|v| v / sum).collect()
}

/// A labelled planning step as the ranker sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct RankerStep {
    /// Each candidate's inputs.
    pub inputs: Vec<RankerInput>,
    /// Each candidate's true gain.
    pub gains: Vec<f32>,
    /// Whether its scene is in the validation split.
    pub validation: bool,
}

/// The ranker's steps of a view-gain dataset, with the network of `planner` for its predictions (its map input
/// zeroed if the planner is blind). Files without ray-walk scores are an error.
pub fn ranker_steps(
    data: &ViewGainExamples,
    planner: &ViewGainPlanner,
) -> Result<Vec<RankerStep>, LearnError> {
    (0..data.len())
        .map(|i| ranker_step(data, planner, i))
        .collect()
}

/// [`ranker_steps`] of the validation split alone: what scoring a ranker needs, for a tenth of the network's
/// predictions.
pub fn validation_ranker_steps(
    data: &ViewGainExamples,
    planner: &ViewGainPlanner,
) -> Result<Vec<RankerStep>, LearnError> {
    (0..data.len())
        .filter(|&i| data.is_validation(i))
        .map(|i| ranker_step(data, planner, i))
        .collect()
}

fn ranker_step(
    data: &ViewGainExamples,
    planner: &ViewGainPlanner,
    i: usize,
) -> Result<RankerStep, LearnError> {
    let step = &data.steps[i];
    if step.walk.len() != step.poses.len() {
        return Err(LearnError::Data(format!(
            "scene {} step {} has no ray-walk scores (labels written before they were recorded or with `--no-walk`: run `vpush dataset views` again without it)",
            step.seed, step.step
        )));
    }
    let predicted = data.predicted_gains(i, planner)?;
    Ok(RankerStep {
        inputs: ranker_inputs(&step.walk, &predicted, &step.poses, usize::from(step.step)),
        gains: step.gains.clone(),
        validation: data.is_validation(i),
    })
}

/// How well a ranker picks each validation step's best candidate.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RankerValidation {
    /// Steps scored.
    pub steps: usize,
    /// The mean listwise loss.
    pub loss: f32,
    /// The true gain of each step's top-ranked candidate over the best true gain, summed over the steps.
    pub chosen_share: f32,
    /// The same ratio averaged over the steps.
    pub mean_step_share: f32,
    /// Mean over steps of the Spearman correlation of the scores and the true gains.
    pub spearman: f32,
}

/// Scores `ranker` on the validation steps.
pub fn validate_ranker(
    ranker: &Ranker,
    steps: &[RankerStep],
    temperature: f32,
) -> RankerValidation {
    let (mut loss, mut chosen, mut best, mut share, mut rho, mut n) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0);
    for step in steps.iter().filter(|s| s.validation) {
        let Some((l, scores)) = ranker.step_loss(&step.inputs, &step.gains, temperature, None)
        else {
            continue;
        };
        let top = (0..scores.len())
            .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
            .unwrap_or(0);
        let step_best = f64::from(step.gains.iter().copied().fold(0.0f32, f32::max));
        loss += f64::from(l);
        chosen += f64::from(step.gains[top]);
        best += step_best;
        share += f64::from(step.gains[top]) / step_best;
        rho += spearman(&scores, &step.gains);
        n += 1;
    }
    let per = |x: f64| if n > 0 { (x / n as f64) as f32 } else { 0.0 };
    RankerValidation {
        steps: n,
        loss: per(loss),
        chosen_share: if best > 0.0 {
            (chosen / best) as f32
        } else {
            0.0
        },
        mean_step_share: per(share),
        spearman: per(rho),
    }
}

/// The ranker in training: its weights, Adam's moments, the epoch, and the best weights so far by the
/// validation steps' chosen share. All of it is the checkpoint, so a resumed run continues exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankerTrainer {
    /// The configuration it trains with.
    pub config: RankerConfig,
    ranker: Ranker,
    first_moment: Vec<f32>,
    second_moment: Vec<f32>,
    updates: u64,
    epoch: usize,
    /// The best weights so far, their epoch (1-based) and validation.
    pub best: Option<(Ranker, usize, RankerValidation)>,
}

impl RankerTrainer {
    /// A fresh ranker.
    pub fn new(config: RankerConfig) -> Result<Self, LearnError> {
        let ranker = Ranker::new(&config)?;
        let n = ranker.params.len();
        Ok(Self {
            config,
            ranker,
            first_moment: vec![0.0; n],
            second_moment: vec![0.0; n],
            updates: 0,
            epoch: 0,
            best: None,
        })
    }

    /// The current weights.
    pub fn ranker(&self) -> &Ranker {
        &self.ranker
    }

    /// Epochs done.
    pub fn epoch(&self) -> usize {
        self.epoch
    }

    /// One pass over the training steps in an order drawn from the seed and the epoch; returns the mean
    /// training loss and the validation after it.
    pub fn train_epoch(
        &mut self,
        steps: &[RankerStep],
    ) -> Result<(f32, RankerValidation), LearnError> {
        let mut order: Vec<usize> = (0..steps.len()).filter(|&i| !steps[i].validation).collect();
        if order.is_empty() {
            return Err(LearnError::Data("no training steps".into()));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(
            self.config.seed ^ (self.epoch as u64 + 1).wrapping_mul(0x9E37_79B9),
        );
        shuffle(&mut rng, &mut order);
        let mut grad = vec![0.0f32; self.ranker.params.len()];
        let (mut loss, mut counted) = (0.0f64, 0usize);
        for chunk in order.chunks(self.config.steps_per_update) {
            grad.fill(0.0);
            let mut in_update = 0usize;
            for &i in chunk {
                let step = &steps[i];
                if let Some((l, _)) = self.ranker.step_loss(
                    &step.inputs,
                    &step.gains,
                    self.config.temperature,
                    Some(&mut grad),
                ) {
                    loss += f64::from(l);
                    in_update += 1;
                }
            }
            if in_update > 0 {
                let scale = 1.0 / in_update as f32;
                grad.iter_mut().for_each(|g| *g *= scale);
                self.adam_update(&grad);
                counted += in_update;
            }
        }
        self.epoch += 1;
        let validation = validate_ranker(&self.ranker, steps, self.config.temperature);
        let better = self
            .best
            .as_ref()
            .is_none_or(|(_, _, b)| validation.chosen_share > b.chosen_share);
        if better {
            self.best = Some((self.ranker.clone(), self.epoch, validation.clone()));
        }
        Ok(((loss / counted.max(1) as f64) as f32, validation))
    }

    /// Adam (betas 0.9 and 0.999, eps 1e-8).
    fn adam_update(&mut self, grad: &[f32]) {
        const BETA1: f32 = 0.9;
        const BETA2: f32 = 0.999;
        self.updates += 1;
        let t = self.updates as i32;
        let c1 = 1.0 - BETA1.powi(t);
        let c2 = 1.0 - BETA2.powi(t);
        let lr = self.config.learning_rate;
        for (((w, m), v), &g) in self
            .ranker
            .params
            .iter_mut()
            .zip(&mut self.first_moment)
            .zip(&mut self.second_moment)
            .zip(grad)
        {
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            *w -= lr * (*m / c1) / ((*v / c2).sqrt() + 1e-8);
        }
    }

    /// Writes the whole state as JSON (floats written so that they read back exactly).
    pub fn save_checkpoint(&self, path: &Path) -> Result<(), LearnError> {
        let text = serde_json::to_string(self).map_err(|e| LearnError::checkpoint(path, e))?;
        vpush_core::write_atomically(path, text.as_bytes())
            .map_err(|e| LearnError::checkpoint(path, e))
    }

    /// Reads a state written by [`Self::save_checkpoint`].
    pub fn load_checkpoint(path: &Path) -> Result<Self, LearnError> {
        let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
        let trainer: Self =
            serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(path, e))?;
        trainer.config.validate()?;
        trainer.ranker.check()?;
        if let Some((best, _, _)) = &trainer.best {
            best.check()?;
        }
        Ok(trainer)
    }
}

/// What `ranker.json` in a model directory holds: the weights the planner uses, how they were chosen, and how
/// they were made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankerManifest {
    /// The configuration it was trained with.
    pub config: RankerConfig,
    /// The shipped weights (the best epoch's).
    pub ranker: Ranker,
    /// Their epoch (1-based).
    pub epoch: usize,
    /// Their validation.
    pub validation: RankerValidation,
    /// Command, data, seeds, git revision, wall time.
    pub provenance: serde_json::Value,
}

/// The manifest's file name.
pub const RANKER_FILE: &str = "ranker.json";

impl RankerManifest {
    /// Reads and checks `ranker.json` of a model directory, `None` when there is none.
    pub fn load(dir: &Path) -> Result<Option<Self>, LearnError> {
        let path = dir.join(RANKER_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
        let manifest: Self =
            serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(&path, e))?;
        manifest.config.validate()?;
        manifest.ranker.check()?;
        Ok(Some(manifest))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steps whose best candidate is the one with the largest first walk score, with distractors in the
    /// other inputs.
    fn synthetic_steps(count: usize, seed: u64) -> Vec<RankerStep> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..count)
            .map(|s| {
                let n = 12;
                let walk: Vec<[f32; WALK_SCORES]> = (0..n)
                    .map(|_| std::array::from_fn(|_| rng.random_range(0.0..5000.0)))
                    .collect();
                let predicted: Vec<f32> = (0..n).map(|_| rng.random_range(0.0..3000.0)).collect();
                let poses: Vec<[f32; 5]> = (0..n)
                    .map(|_| [rng.random_range(-0.3..0.3), 0.5, 1.2, 0.0, 30.0])
                    .collect();
                RankerStep {
                    inputs: ranker_inputs(&walk, &predicted, &poses, s % 6),
                    gains: walk.iter().map(|w| w[0]).collect(),
                    validation: s % 10 == 9,
                }
            })
            .collect()
    }

    fn small_config() -> RankerConfig {
        RankerConfig {
            hidden: 8,
            epochs: 3,
            learning_rate: 3e-3,
            ..RankerConfig::default()
        }
    }

    #[test]
    fn the_backward_pass_is_the_gradient_of_the_listwise_loss() {
        let config = small_config();
        let mut ranker = Ranker::new(&config).expect("ranker");
        let step = &synthetic_steps(1, 3)[0];
        let mut grad = vec![0.0f32; ranker.params.len()];
        ranker
            .step_loss(
                &step.inputs,
                &step.gains,
                config.temperature,
                Some(&mut grad),
            )
            .expect("a loss");
        let mut checked = 0;
        for i in (0..ranker.params.len()).step_by(7) {
            let h = 1e-3f32;
            let original = ranker.params[i];
            ranker.params[i] = original + h;
            let up = ranker.step_loss(&step.inputs, &step.gains, config.temperature, None);
            ranker.params[i] = original - h;
            let down = ranker.step_loss(&step.inputs, &step.gains, config.temperature, None);
            ranker.params[i] = original;
            let numeric = (up.expect("loss").0 - down.expect("loss").0) / (2.0 * h);
            assert!(
                (numeric - grad[i]).abs() <= 2e-3 + 0.05 * grad[i].abs(),
                "parameter {i}: backward {} against finite differences {numeric}",
                grad[i]
            );
            checked += 1;
        }
        assert!(checked > 20);
    }

    #[test]
    fn training_learns_to_put_the_best_candidate_first() {
        let steps = synthetic_steps(300, 5);
        let mut trainer = RankerTrainer::new(RankerConfig {
            epochs: 10,
            ..small_config()
        })
        .expect("trainer");
        let before = validate_ranker(trainer.ranker(), &steps, 0.1).chosen_share;
        let mut after = 0.0;
        for _ in 0..10 {
            after = trainer.train_epoch(&steps).expect("epoch").1.chosen_share;
        }
        assert!(
            after > 0.95,
            "the top candidate keeps {after} of the best gain (before training {before})"
        );
        assert!(after > before);
    }

    #[test]
    fn a_resumed_run_continues_bit_for_bit() {
        let steps = synthetic_steps(60, 7);
        let mut straight = RankerTrainer::new(small_config()).expect("trainer");
        let mut interrupted = straight.clone();
        straight.train_epoch(&steps).expect("epoch");
        straight.train_epoch(&steps).expect("epoch");
        interrupted.train_epoch(&steps).expect("epoch");
        let dir = std::env::temp_dir().join(format!("vpush-ranker-resume-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("state.json");
        interrupted.save_checkpoint(&path).expect("save");
        let mut resumed = RankerTrainer::load_checkpoint(&path).expect("load");
        resumed.train_epoch(&steps).expect("epoch");
        assert_eq!(resumed, straight);
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn damaged_weights_are_an_error_not_a_panic() {
        let dir = std::env::temp_dir().join(format!("vpush-ranker-damaged-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("state.json");
        RankerTrainer::new(small_config())
            .expect("trainer")
            .save_checkpoint(&path)
            .expect("save");
        let text = std::fs::read_to_string(&path).expect("read");
        std::fs::write(&path, text.replacen("\"hidden\":8", "\"hidden\":9", 2)).expect("write");
        assert!(RankerTrainer::load_checkpoint(&path).is_err());
        std::fs::write(&path, "{").expect("write");
        assert!(RankerTrainer::load_checkpoint(&path).is_err());
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn standardised_inputs_ignore_a_step_wide_offset() {
        let walk = vec![
            [10.0, 20.0, 5.0, 1.0, 3.0, 4.0],
            [100.0, 40.0, 9.0, 2.0, 1.0, 8.0],
        ];
        let poses = vec![[0.0, 0.5, 1.2, 0.0, 30.0]; 2];
        let a = ranker_inputs(&walk, &[50.0, 500.0], &poses, 1);
        let b = ranker_inputs(&walk, &[500.0, 5000.0], &poses, 1);
        // Scaling the prediction by ten shifts its log by a constant: the standardised value does not change.
        for k in 0..2 {
            assert!((a[k][MAP_VALUES + 6] - b[k][MAP_VALUES + 6]).abs() < 1e-2);
            assert!(a[k][MAP_VALUES + 6].abs() <= 1.0 + 1e-3);
        }
    }
}
