//! Training the push network on measured pushes: loading `vpush-pushes/1` files and labelling them with a
//! [`LabelRule`] and a [`PushUtility`] (so a new rule needs no new simulation), a split by scene seed, epochs of
//! Adam on the objective's loss, validation (accuracy and ROC AUC against the label; what the greedy choice in
//! each validation scene uncovers and moves against a random choice), checkpoints that resume exactly.

use std::io::BufReader;
use std::path::{Path, PathBuf};
use vpush_formats::PushDatasetReader;
use vpush_push::{LabelRule, PushMapConfig, PushMeasurement, PushUtility, PUSH_MAP_CHANNELS};

use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::training::{load_checkpoint, save_checkpoint, shuffle};
use crate::{
    is_validation_seed, objective_loss, Adam, LearnError, PushNet, PushNetConfig, PushObjective,
    UTILITY_TARGET_SCALE,
};

/// Labelled push maps.
#[derive(Clone, Debug, Default)]
pub struct PushExamples {
    /// Pixels per side of the push maps.
    pub size: usize,
    /// The push-map geometry they were made with.
    pub push_map: PushMapConfig,
    /// The push maps as stored, one after another.
    pub maps: Vec<u8>,
    /// 1 for a good push under the rule.
    pub labels: Vec<u8>,
    /// The utility of each, in percent of the region ([`UTILITY_TARGET_SCALE`]).
    pub utilities: Vec<f32>,
    /// The raw measurement of each.
    pub measurements: Vec<PushMeasurement>,
}

impl PushExamples {
    /// Number of examples.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The training target of example `i` under `objective`.
    fn target(&self, i: usize, objective: PushObjective) -> f32 {
        match objective {
            PushObjective::Label => f32::from(self.labels[i]),
            PushObjective::Utility => self.utilities[i],
        }
    }

    fn map_len(&self) -> usize {
        PUSH_MAP_CHANNELS * self.size * self.size
    }

    /// Whether example `i` belongs to the validation split (by its scene's seed, so no scene is in both).
    pub fn is_validation(&self, i: usize) -> bool {
        is_validation_seed(self.measurements[i].seed)
    }

    /// Appends example `i` as network input; `mirror` flips it across the push axis (rows reversed).
    fn append_input(&self, i: usize, mirror: bool, out: &mut Vec<f32>) {
        let map = &self.maps[i * self.map_len()..(i + 1) * self.map_len()];
        let n = self.size;
        for c in 0..PUSH_MAP_CHANNELS {
            for r in 0..n {
                let row = if mirror { n - 1 - r } else { r };
                let start = (c * n + row) * n;
                out.extend(map[start..start + n].iter().map(|&b| f32::from(b) / 255.0));
            }
        }
    }
}

/// Reads every sample of the given files (in order), labels it with `rule` and values it with `utility`. All
/// files must share one push-map geometry.
pub fn load_push_examples(
    paths: &[PathBuf],
    rule: &LabelRule,
    utility: &PushUtility,
) -> Result<PushExamples, LearnError> {
    rule.validate()?;
    utility.validate()?;
    let mut out = PushExamples::default();
    for path in paths {
        let file = std::fs::File::open(path).map_err(|e| LearnError::io(path, e))?;
        let reader = PushDatasetReader::new(BufReader::new(file))?;
        let geometry = reader.header().push_map.clone();
        if out.size == 0 {
            out.size = geometry.size;
            out.push_map = geometry;
        } else if geometry != out.push_map {
            return Err(LearnError::Data(format!(
                "{} has push maps {geometry:?}, the files before it {:?}",
                path.display(),
                out.push_map
            )));
        }
        for sample in reader.read_all()? {
            out.maps.extend(sample.push_map.to_bytes());
            out.labels.push(u8::from(rule.label(&sample.measurement)));
            out.utilities
                .push(UTILITY_TARGET_SCALE * utility.of(&sample.measurement));
            out.measurements.push(sample.measurement);
        }
    }
    if out.is_empty() {
        return Err(LearnError::Data("no pushes in the given files".into()));
    }
    Ok(out)
}

/// How well the network scores the pushes of the validation split.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PushValidation {
    /// Validation examples.
    pub count: usize,
    /// Of them good.
    pub positives: usize,
    /// Mean loss of the objective.
    pub loss: f32,
    /// Share classified correctly at output 0 (as a logit: probability 0.5), against the label.
    pub accuracy: f32,
    /// Area under the ROC curve of the output against the label (0.5 is chance).
    pub roc_auc: f32,
    /// The greedy choice against a random one, scene by scene.
    pub choice: ChoiceValidation,
}

/// What the highest-scoring push of each validation scene did, against the mean of the scene's pushes (a
/// random choice) and the push of the highest measured utility (a clairvoyant choice); means over scenes,
/// blocked pushes left out as the arm leaves them out.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ChoiceValidation {
    /// Validation scenes with at least one push that could start.
    pub scenes: usize,
    /// h(M) uncovered by the chosen push (fraction of the region).
    pub chosen_gain: f32,
    /// Mean h(M) uncovered by the scene's pushes.
    pub random_gain: f32,
    /// h(M) uncovered by the push of the highest measured utility.
    pub best_gain: f32,
    /// Summed displacement of the chosen push, metres.
    pub chosen_displacement_m: f32,
    /// Mean summed displacement of the scene's pushes, metres.
    pub random_displacement_m: f32,
    /// Utility of the chosen push, percent of the region.
    pub chosen_utility: f32,
    /// Mean utility of the scene's pushes, percent of the region.
    pub random_utility: f32,
}

/// Area under the ROC curve of scores against 0/1 labels: the probability that a random positive scores above
/// a random negative, ties counting half (Mann-Whitney). `None` without both classes.
pub fn roc_auc(scores: &[f32], labels: &[u8]) -> Option<f32> {
    let mut order: Vec<usize> = (0..scores.len().min(labels.len())).collect();
    order.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]));
    let positives = order.iter().filter(|&&i| labels[i] != 0).count();
    let negatives = order.len() - positives;
    if positives == 0 || negatives == 0 {
        return None;
    }
    // Sum of the positives' ranks, ties at their mean rank.
    let mut rank_sum = 0.0f64;
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && scores[order[j + 1]] == scores[order[i]] {
            j += 1;
        }
        let mean_rank = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += mean_rank * order[i..=j].iter().filter(|&&k| labels[k] != 0).count() as f64;
        i = j + 1;
    }
    let (p, n) = (positives as f64, negatives as f64);
    Some(((rank_sum - p * (p + 1.0) / 2.0) / (p * n)) as f32)
}

/// The push network, its optimiser and its position in training.
pub struct PushTrainer {
    net: PushNet,
    adam: Adam,
    rng: ChaCha8Rng,
    epoch: usize,
}

impl PushTrainer {
    /// A fresh network for push maps of `input_size` pixels, and its optimiser.
    pub fn new(config: PushNetConfig, input_size: usize, seed: u64) -> Result<Self, LearnError> {
        let net = PushNet::new(config, input_size, seed)?;
        let adam = Adam::new(net.params(), net.config().learning_rate)?;
        Ok(Self {
            net,
            adam,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x9B5E_7A11),
            epoch: 0,
        })
    }

    /// The network.
    pub fn net(&self) -> &PushNet {
        &self.net
    }

    /// Epochs completed.
    pub fn epoch(&self) -> usize {
        self.epoch
    }

    /// One epoch over the training split in a seeded order (each map mirrored with probability 1/2 when the
    /// configuration says so); `on_batch(done, total, loss)` after each batch. Returns the mean loss.
    pub fn train_epoch(
        &mut self,
        data: &PushExamples,
        on_batch: &mut dyn FnMut(usize, usize, f32),
    ) -> Result<f32, LearnError> {
        if data.size != self.net.input_size() {
            return Err(LearnError::Data(format!(
                "push maps of {} pixels for a network of {}",
                data.size,
                self.net.input_size()
            )));
        }
        let mut order: Vec<usize> = (0..data.len())
            .filter(|&i| !data.is_validation(i))
            .collect();
        if order.is_empty() {
            return Err(LearnError::Data("no training pushes".into()));
        }
        shuffle(&mut self.rng, &mut order);
        let batch = self.net.config().batch;
        let total = order.len().div_ceil(batch);
        let mut sum = 0.0f64;
        let (mut inputs, mut labels) = (Vec::new(), Vec::new());
        for (k, chunk) in order.chunks(batch).enumerate() {
            inputs.clear();
            labels.clear();
            for &i in chunk {
                let mirror = self.net.config().mirror && self.rng.random::<bool>();
                data.append_input(i, mirror, &mut inputs);
                labels.push(data.target(i, self.net.config().objective));
            }
            let loss = self.net.loss(&inputs, &labels)?;
            self.adam.step(&loss.backward()?)?;
            let value: f32 = loss.to_scalar()?;
            sum += f64::from(value);
            on_batch(k + 1, total, value);
        }
        self.epoch += 1;
        Ok((sum / total as f64) as f32)
    }

    /// Loss, accuracy, ROC AUC and the greedy choice on the validation split.
    pub fn validate(&self, data: &PushExamples) -> Result<PushValidation, LearnError> {
        validate_push_net(&self.net, data)
    }

    /// Writes weights, optimiser, generator and epoch to one file.
    pub fn save_checkpoint(&self, path: &Path) -> Result<(), LearnError> {
        save_checkpoint(
            self.net.named_tensors("net."),
            &self.adam,
            &self.rng,
            self.epoch,
            path,
        )
    }

    /// Continues from a checkpoint of a trainer with the same configuration.
    pub fn load_checkpoint(&mut self, path: &Path) -> Result<(), LearnError> {
        let (t, epoch) = load_checkpoint(path, &mut self.adam, &mut self.rng)?;
        self.net.assign_from(&t, "net.", path)?;
        self.epoch = epoch;
        Ok(())
    }
}

/// [`PushTrainer::validate`] for any network.
pub fn validate_push_net(net: &PushNet, data: &PushExamples) -> Result<PushValidation, LearnError> {
    let idx: Vec<usize> = (0..data.len()).filter(|&i| data.is_validation(i)).collect();
    if idx.is_empty() {
        return Err(LearnError::Data(
            "no validation pushes (scene seeds ending in 9)".into(),
        ));
    }
    let mut scores = Vec::with_capacity(idx.len());
    let mut inputs = Vec::new();
    for chunk in idx.chunks(256) {
        inputs.clear();
        for &i in chunk {
            data.append_input(i, false, &mut inputs);
        }
        scores.extend(net.logits(&inputs)?);
    }
    let labels: Vec<u8> = idx.iter().map(|&i| data.labels[i]).collect();
    let correct = scores
        .iter()
        .zip(&labels)
        .filter(|&(&l, &t)| (l > 0.0) == (t != 0))
        .count();
    let n = idx.len();
    let objective = net.config().objective;
    let targets: Vec<f32> = idx.iter().map(|&i| data.target(i, objective)).collect();
    let loss = objective_loss(
        objective,
        &Tensor::from_slice(&scores, n, &Device::Cpu)?,
        &Tensor::from_slice(&targets, n, &Device::Cpu)?,
    )?
    .to_scalar::<f32>()?;
    Ok(PushValidation {
        count: n,
        positives: labels.iter().filter(|&&t| t != 0).count(),
        loss,
        accuracy: correct as f32 / n as f32,
        roc_auc: roc_auc(&scores, &labels).unwrap_or(0.5),
        choice: choice_validation(data, &idx, &scores),
    })
}

/// [`ChoiceValidation`] of `scores` for the examples `idx` (grouped by scene seed, in any order).
fn choice_validation(data: &PushExamples, idx: &[usize], scores: &[f32]) -> ChoiceValidation {
    let mut by_scene: std::collections::BTreeMap<u64, Vec<(usize, f32)>> = Default::default();
    for (&i, &score) in idx.iter().zip(scores) {
        if !data.measurements[i].blocked {
            by_scene
                .entry(data.measurements[i].seed)
                .or_default()
                .push((i, score));
        }
    }
    let mut out = ChoiceValidation {
        scenes: by_scene.len(),
        ..ChoiceValidation::default()
    };
    if by_scene.is_empty() {
        return out;
    }
    let scenes = by_scene.len() as f32;
    for pushes in by_scene.values() {
        let by = |key: &dyn Fn(&(usize, f32)) -> f32| {
            pushes
                .iter()
                .max_by(|a, b| key(a).total_cmp(&key(b)))
                .map_or(0, |p| p.0)
        };
        let chosen = by(&|p| p.1);
        let best = by(&|p| data.utilities[p.0]);
        let mean = |f: &dyn Fn(usize) -> f32| {
            pushes.iter().map(|p| f(p.0)).sum::<f32>() / pushes.len() as f32
        };
        let gain = |i: usize| data.measurements[i].entropy_gain();
        let displacement = |i: usize| data.measurements[i].total_displacement_m;
        out.chosen_gain += gain(chosen) / scenes;
        out.best_gain += gain(best) / scenes;
        out.random_gain += mean(&gain) / scenes;
        out.chosen_displacement_m += displacement(chosen) / scenes;
        out.random_displacement_m += mean(&displacement) / scenes;
        out.chosen_utility += data.utilities[chosen] / scenes;
        out.random_utility += mean(&|i| data.utilities[i]) / scenes;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roc_auc_of_hand_made_scores() {
        // Perfect, reversed, and one inversion out of four pairs.
        assert_eq!(roc_auc(&[0.1, 0.2, 0.8, 0.9], &[0, 0, 1, 1]), Some(1.0));
        assert_eq!(roc_auc(&[0.9, 0.8, 0.2, 0.1], &[0, 0, 1, 1]), Some(0.0));
        assert_eq!(roc_auc(&[0.1, 0.5, 0.4, 0.9], &[0, 0, 1, 1]), Some(0.75));
        // Ties count half.
        assert_eq!(roc_auc(&[0.5, 0.5], &[0, 1]), Some(0.5));
        assert_eq!(roc_auc(&[0.5, 0.7], &[1, 1]), None);
    }
}
