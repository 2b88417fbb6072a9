//! Training the view-gain predictor on labels from `vpush dataset views`: loading `vpush-view-gains/1` files, a
//! split by scene seed, epochs of Adam on the squared error of the gains, validation by how well the
//! predictions rank each step's candidates, checkpoints that resume exactly.

use std::io::BufReader;
use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use vpush_formats::{ViewGainReader, ViewGainStep};
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::CameraConfig;

use crate::map_input::{INPUT_COLS, INPUT_ROWS};
use crate::training::{load_checkpoint, save_checkpoint, shuffle};
use crate::view_gain_input::{
    pose_of_values, ProbeFan, RegionFrame, GAIN_INPUT_CHANNELS, GAIN_INPUT_LEN,
};
use crate::{is_validation_seed, Adam, LearnError, ViewGainBatch, ViewGainConfig, ViewGainNet};

/// Labelled planning steps, with the camera and map geometry their candidates are looked up in.
#[derive(Clone, Debug)]
pub struct ViewGainExamples {
    /// The map inputs as stored, one after another.
    pub inputs: Vec<u8>,
    /// Each step's candidates and gains.
    pub steps: Vec<ViewGainStep>,
    camera: CameraConfig,
    frame: RegionFrame,
}

impl ViewGainExamples {
    /// No steps yet, for candidates looked up with `camera` on a map of `map`.
    pub fn new(camera: &CameraConfig, map: &MapConfig) -> Result<Self, LearnError> {
        Ok(Self {
            inputs: Vec::new(),
            steps: Vec::new(),
            camera: camera.clone(),
            frame: RegionFrame::of_map(&OccupancyHeightMap::new(map.clone())?),
        })
    }

    /// Adds a step and its map input.
    pub fn push(&mut self, step: ViewGainStep, input: &[u8]) -> Result<(), LearnError> {
        if input.len() != GAIN_INPUT_LEN || step.poses.len() != step.gains.len() {
            return Err(LearnError::Data(format!(
                "a step of {} poses, {} gains and a map input of {} values",
                step.poses.len(),
                step.gains.len(),
                input.len()
            )));
        }
        self.inputs.extend_from_slice(input);
        self.steps.push(step);
        Ok(())
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Labelled candidates over all steps.
    pub fn candidates(&self) -> usize {
        self.steps.iter().map(|s| s.gains.len()).sum()
    }

    /// The gains `planner`'s network predicts for step `i`'s candidates.
    pub fn predicted_gains(
        &self,
        i: usize,
        planner: &crate::ViewGainPlanner,
    ) -> Result<Vec<f32>, LearnError> {
        let input = &self.inputs[i * GAIN_INPUT_LEN..(i + 1) * GAIN_INPUT_LEN];
        planner.gains_of_poses(input, &self.frame, &self.camera, &self.steps[i].poses)
    }

    /// Whether step `i` belongs to the validation split (by its scene's seed, so no scene is in both).
    pub fn is_validation(&self, i: usize) -> bool {
        is_validation_seed(self.steps[i].seed)
    }

    /// Appends step `i` and the candidates `which` of it (all when `None`) to a batch; returns their gains.
    pub fn append(
        &self,
        i: usize,
        which: Option<&[usize]>,
        fan: ProbeFan,
        batch: &mut ViewGainBatch,
    ) -> Result<Vec<f32>, LearnError> {
        let input = &self.inputs[i * GAIN_INPUT_LEN..(i + 1) * GAIN_INPUT_LEN];
        let map = batch.push_map(input)?;
        let step = &self.steps[i];
        let all: Vec<usize> = (0..step.poses.len()).collect();
        let which = which.unwrap_or(&all);
        let mut gains = Vec::with_capacity(which.len());
        for &k in which {
            let (Some(pose), Some(&gain)) = (step.poses.get(k), step.gains.get(k)) else {
                return Err(LearnError::Data(format!("step {i} has no candidate {k}")));
            };
            let lookups = self
                .frame
                .lookups(&self.camera, &pose_of_values(pose), fan)?;
            batch.push_candidate(map, &lookups);
            gains.push(gain);
        }
        Ok(gains)
    }
}

/// Reads every step of the given files (in order); the candidates are looked up with `camera` on a map of
/// `map` (the configuration the labels were made with).
pub fn load_view_gain_examples(
    paths: &[PathBuf],
    camera: &CameraConfig,
    map: &MapConfig,
) -> Result<ViewGainExamples, LearnError> {
    let mut out = ViewGainExamples::new(camera, map)?;
    for path in paths {
        let file = std::fs::File::open(path).map_err(|e| LearnError::io(path, e))?;
        let reader = ViewGainReader::new(BufReader::new(file))?;
        let h = reader.header();
        if [h.channels, h.rows, h.cols] != [GAIN_INPUT_CHANNELS, INPUT_ROWS, INPUT_COLS] {
            return Err(LearnError::Data(format!(
                "{} has map inputs of {} x {} x {}; this build reads {GAIN_INPUT_CHANNELS} x {INPUT_ROWS} x {INPUT_COLS}",
                path.display(),
                h.channels,
                h.rows,
                h.cols
            )));
        }
        for sample in reader.read_all()? {
            if !sample.step.gains.is_empty() {
                out.push(sample.step, &sample.input)?;
            }
        }
    }
    if out.is_empty() {
        return Err(LearnError::Data(
            "no labelled steps in the given files".into(),
        ));
    }
    Ok(out)
}

/// How well the predictions rank the candidates of the validation steps.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ViewGainValidation {
    /// Steps scored.
    pub steps: usize,
    /// Mean squared error in gain units.
    pub loss: f32,
    /// Mean over steps of the Spearman correlation between predicted and true gains.
    pub spearman: f32,
    /// The true gain of the candidate each step's prediction ranks first, over the best true gain, summed over
    /// the steps: what greedy planning on the prediction keeps of the oracle's one-step gain.
    pub chosen_share: f32,
}

/// Spearman's rank correlation of two f32 series ([`vpush_core::stats::spearman`]); 0 when either side is
/// constant.
pub fn spearman(a: &[f32], b: &[f32]) -> f64 {
    let widen = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
    vpush_core::stats::spearman(&widen(a), &widen(b))
}

/// Validation of any network on the validation split (its map zeroed when `blind`).
pub fn validate_view_gain_net(
    net: &ViewGainNet,
    data: &ViewGainExamples,
    blind: bool,
) -> Result<ViewGainValidation, LearnError> {
    let planner = crate::ViewGainPlanner::new(net)?;
    let planner = if blind { planner.blind() } else { planner };
    let unit = f64::from(net.config().gain_unit_cells);
    let (mut loss, mut rho, mut chosen, mut best, mut steps) = (0.0f64, 0.0f64, 0.0, 0.0, 0usize);
    let mut candidates = 0usize;
    for i in (0..data.len()).filter(|&i| data.is_validation(i)) {
        let step = &data.steps[i];
        let predicted = data.predicted_gains(i, &planner)?;
        for (p, g) in predicted.iter().zip(&step.gains) {
            loss += ((f64::from(*p) - f64::from(*g)) / unit).powi(2);
        }
        candidates += predicted.len();
        rho += spearman(&predicted, &step.gains);
        let first = (0..predicted.len()).max_by(|&a, &b| predicted[a].total_cmp(&predicted[b]));
        chosen += first.map_or(0.0, |k| f64::from(step.gains[k]));
        best += step.gains.iter().copied().fold(0.0f32, f32::max) as f64;
        steps += 1;
    }
    if steps == 0 {
        return Err(LearnError::Data("no validation steps".into()));
    }
    Ok(ViewGainValidation {
        steps,
        loss: (loss / candidates.max(1) as f64) as f32,
        spearman: (rho / steps as f64) as f32,
        chosen_share: if best > 0.0 {
            (chosen / best) as f32
        } else {
            0.0
        },
    })
}

/// The network, its optimiser and the batch order: all a resumed run needs.
pub struct ViewGainTrainer {
    net: ViewGainNet,
    adam: Adam,
    rng: ChaCha8Rng,
    epoch: usize,
}

impl ViewGainTrainer {
    /// A fresh network and its optimiser.
    pub fn new(config: ViewGainConfig, seed: u64) -> Result<Self, LearnError> {
        let net = ViewGainNet::new(config, seed)?;
        let adam = Adam::new(net.params(), net.config().learning_rate)?;
        Ok(Self {
            net,
            adam,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6A1E_5EED),
            epoch: 0,
        })
    }

    /// The network.
    pub fn net(&self) -> &ViewGainNet {
        &self.net
    }

    /// Epochs completed.
    pub fn epoch(&self) -> usize {
        self.epoch
    }

    /// One epoch over the training split in a seeded order; `on_batch(done, total, loss)` after each batch.
    /// Returns the mean loss.
    pub fn train_epoch(
        &mut self,
        data: &ViewGainExamples,
        on_batch: &mut dyn FnMut(usize, usize, f32),
    ) -> Result<f32, LearnError> {
        let mut order: Vec<usize> = (0..data.len())
            .filter(|&i| !data.is_validation(i))
            .collect();
        if order.is_empty() {
            return Err(LearnError::Data("no training steps".into()));
        }
        shuffle(&mut self.rng, &mut order);
        let total = order.len().div_ceil(self.net.config().batch);
        let mut sum = 0.0f64;
        for (k, chunk) in order.chunks(self.net.config().batch).enumerate() {
            let mut batch = ViewGainBatch::default();
            let mut targets = Vec::new();
            for &i in chunk {
                let mut which: Vec<usize> = (0..data.steps[i].poses.len()).collect();
                shuffle(&mut self.rng, &mut which);
                which.truncate(self.net.config().candidates_per_step);
                let fan = self.net.config().fan;
                targets.extend(data.append(i, Some(&which), fan, &mut batch)?);
            }
            let loss = self.net.loss(&batch, &targets)?;
            self.adam.step(&loss.backward()?)?;
            let value: f32 = loss.to_scalar()?;
            sum += f64::from(value);
            on_batch(k + 1, total, value);
        }
        self.epoch += 1;
        Ok((sum / total as f64) as f32)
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;
    use vpush_sim::THREE_P_VIEWS;

    /// Steps of seeds 0..20 (seed 9 and 19 for validation) with random maps and poses near the 3P views, and
    /// gains that grow with the unknown share of the map.
    fn examples() -> ViewGainExamples {
        let mut data =
            ViewGainExamples::new(&CameraConfig::default(), &MapConfig::default()).expect("data");
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for seed in 0..20u64 {
            let input: Vec<u8> = (0..GAIN_INPUT_LEN).map(|_| rng.random()).collect();
            let poses: Vec<[f32; 5]> = (0..6)
                .map(|k| {
                    let p = THREE_P_VIEWS[k % 3];
                    [
                        p.x_m + 0.01 * k as f32,
                        p.y_m,
                        p.z_m,
                        p.yaw_deg,
                        p.pitch_deg + k as f32,
                    ]
                })
                .collect();
            let gains = (0..6)
                .map(|k| 200.0 * k as f32 + f32::from(input[k]))
                .collect();
            data.push(
                ViewGainStep {
                    seed,
                    step: 0,
                    poses,
                    gains,
                    walk: Vec::new(),
                },
                &input,
            )
            .expect("step");
        }
        data
    }

    fn config() -> ViewGainConfig {
        ViewGainConfig {
            channels: vec![4, 4],
            hidden: 8,
            batch: 4,
            candidates_per_step: 3,
            ..ViewGainConfig::default()
        }
    }

    #[test]
    fn a_resumed_run_is_bit_identical_to_an_uninterrupted_one_and_saved_weights_load_exactly() {
        let data = examples();
        let dir = std::env::temp_dir().join(format!("vpush-view-gain-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let mut straight = ViewGainTrainer::new(config(), 7).expect("trainer");
        for _ in 0..2 {
            straight
                .train_epoch(&data, &mut |_, _, _| {})
                .expect("epoch");
        }
        let mut first = ViewGainTrainer::new(config(), 7).expect("trainer");
        first.train_epoch(&data, &mut |_, _, _| {}).expect("epoch");
        let checkpoint = dir.join("checkpoint.safetensors");
        first.save_checkpoint(&checkpoint).expect("save");
        let mut resumed = ViewGainTrainer::new(config(), 99).expect("trainer");
        resumed.load_checkpoint(&checkpoint).expect("load");
        assert_eq!(resumed.epoch(), 1);
        resumed
            .train_epoch(&data, &mut |_, _, _| {})
            .expect("epoch");
        let weights = |t: &ViewGainTrainer| -> Vec<Vec<f32>> {
            t.net()
                .named_tensors("")
                .into_iter()
                .map(|(_, v)| v.flatten_all().and_then(|v| v.to_vec1()).expect("values"))
                .collect()
        };
        assert_eq!(weights(&straight), weights(&resumed));
        let path = dir.join("weights.safetensors");
        straight.net().save(&path).expect("save");
        let loaded = ViewGainNet::new(config(), 0).expect("net");
        loaded.load_weights(&path).expect("load");
        assert_eq!(
            validate_view_gain_net(straight.net(), &data, false).expect("validation"),
            validate_view_gain_net(&loaded, &data, false).expect("validation")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn training_lowers_the_loss_on_the_training_steps() {
        let data = examples();
        let mut trainer = ViewGainTrainer::new(config(), 2).expect("trainer");
        let first = trainer
            .train_epoch(&data, &mut |_, _, _| {})
            .expect("epoch");
        let mut last = first;
        for _ in 0..15 {
            last = trainer
                .train_epoch(&data, &mut |_, _, _| {})
                .expect("epoch");
        }
        assert!(last < 0.8 * first, "loss {first} -> {last}");
    }

    #[test]
    fn spearman_is_one_for_the_same_order_and_minus_one_for_the_reverse() {
        let a = [1.0, 5.0, 3.0, 2.0];
        assert!((spearman(&a, &[10.0, 50.0, 30.0, 20.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[4.0, 0.0, 2.0, 3.0]) + 1.0).abs() < 1e-12);
        assert_eq!(spearman(&a, &[1.0; 4]), 0.0);
        assert_eq!(
            vpush_core::stats::ranks(&[2.0, 1.0, 2.0]),
            vec![1.5, 0.0, 1.5]
        );
    }
}
