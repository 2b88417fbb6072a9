//! The view-gain predictor: how many unknown cells a candidate view would reveal, predicted from the map.
//!
//! The map is encoded once per step: a small convolution stack (the first layer at stride 2) turns the
//! three-channel map input ([`crate::view_gain_input`]) into a feature grid at 16 mm. Each candidate is a fan
//! of probe rays; a ray reads the features where it crosses four horizontal planes above the board (what stands
//! in front of the point it would see, and that point), adds its geometry, and a small shared MLP gives the
//! share of the ray's board footprint that its view would reveal. A view's gain is the sum over its rays of
//! share times footprint, in cells. The footprint carries the projective geometry, which the network need not
//! learn; the map carries what is hidden where.
//!
//! [`ViewGainNet`] is the candle graph training differentiates; [`ViewGainWeights`] is the same arithmetic
//! without candle for planning (the convolutions on the shared direct kernel, the first MLP layer folded into
//! per-pixel tables so a ray costs a few adds); a test holds the two together.

use std::path::Path;

use candle_core::{DType, Device, Tensor, Var, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use vpush_core::setting::{check, check_each, check_positive};

use crate::conv::{ConvSpec, PackedConv};
use crate::map_input::{INPUT_COLS, INPUT_ROWS};
use crate::params::{load_tensors, save_tensors};
use crate::simd::with_wide_vectors;
use crate::view_gain_input::{
    ProbeFan, ViewRayLookups, FEATURE_PIXELS, GAIN_INPUT_CHANNELS, GAIN_INPUT_LEN, PLANES,
    RAY_GEOMETRY_LEN,
};
use crate::{LearnError, ParamSet};

/// The architecture and its training schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewGainConfig {
    /// The probe rays of a candidate.
    pub fan: ProbeFan,
    /// Output channels of the convolutions (the first at stride 2).
    pub channels: Vec<usize>,
    /// Width of the per-ray MLP's hidden layer.
    pub hidden: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Planning steps (maps) per batch, each with all its candidates.
    pub batch: usize,
    /// Candidates of each step a training batch takes (drawn anew every epoch): a step's candidates share
    /// one map, so a few of them teach nearly what all do, at a fraction of the cost.
    pub candidates_per_step: usize,
    /// Epochs.
    pub epochs: usize,
    /// Gains are compared in units of this many cells (the loss is the mean squared error in these units).
    pub gain_unit_cells: f32,
}

impl Default for ViewGainConfig {
    fn default() -> Self {
        Self {
            fan: ProbeFan::default(),
            channels: vec![16, 16, 16],
            hidden: 32,
            learning_rate: 1e-3,
            batch: 16,
            candidates_per_step: 32,
            epochs: 20,
            gain_unit_cells: 1000.0,
        }
    }
}

impl ViewGainConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), LearnError> {
        check("views.net.fan.rays_x", self.fan.rays_x, 1, 64)?;
        check("views.net.fan.rays_y", self.fan.rays_y, 1, 64)?;
        check("views.net.channels (layers)", self.channels.len(), 1, 16)?;
        check_each("views.net.channels", &self.channels, 1, 256)?;
        check("views.net.hidden", self.hidden, 1, 1024)?;
        check_positive("views.net.learning_rate", self.learning_rate, 1.0)?;
        check("views.net.batch", self.batch, 1, 4096)?;
        check(
            "views.net.candidates_per_step",
            self.candidates_per_step,
            1,
            4096,
        )?;
        check("views.net.epochs", self.epochs, 0, 100_000)?;
        check_positive("views.net.gain_unit_cells", self.gain_unit_cells, 1e9)?;
        Ok(())
    }
}

/// A batch in the layout of the graph: maps, and per candidate its rays' lookups.
#[derive(Clone, Debug, Default)]
pub struct ViewGainBatch {
    /// Maps, `GAIN_INPUT_LEN` values in [0, 1] each.
    pub inputs: Vec<f32>,
    /// Per ray and plane, the row of the batch's stacked feature table: map `b`'s pixel `p` is
    /// `b * (FEATURE_PIXELS + 1) + p`, and `FEATURE_PIXELS` is that map's zero row.
    pub rows: Vec<u32>,
    /// Per ray, its geometry.
    pub geometry: Vec<f32>,
    /// Per ray, its board footprint in cells.
    pub footprint_cells: Vec<f32>,
    /// Candidates in the batch.
    pub candidates: usize,
}

impl ViewGainBatch {
    /// Appends a map (its bytes as stored; all zero for the blind ablation) and returns its index.
    pub fn push_map(&mut self, input: &[u8]) -> Result<usize, LearnError> {
        if input.len() != GAIN_INPUT_LEN {
            return Err(LearnError::Data(format!(
                "a map input of {} values, the network's {GAIN_INPUT_LEN}",
                input.len()
            )));
        }
        self.inputs
            .extend(input.iter().map(|&b| f32::from(b) / 255.0));
        Ok(self.inputs.len() / GAIN_INPUT_LEN - 1)
    }

    /// Appends a candidate of map `map`.
    pub fn push_candidate(&mut self, map: usize, lookups: &ViewRayLookups) {
        let base = (map * (FEATURE_PIXELS + 1)) as u32;
        self.rows.extend(lookups.pixels.iter().map(|&p| base + p));
        self.geometry.extend_from_slice(&lookups.geometry);
        self.footprint_cells
            .extend_from_slice(&lookups.footprint_cells);
        self.candidates += 1;
    }

    fn maps(&self) -> usize {
        self.inputs.len() / GAIN_INPUT_LEN
    }
}

/// The initial logit of every ray's revealed share.
const INITIAL_SHARE_LOGIT: f32 = -4.0;

/// The model.
#[derive(Clone, Debug)]
pub struct ViewGainNet {
    config: ViewGainConfig,
    params: ParamSet,
    convs: Vec<(Var, Var)>,
    ray_hidden: (Var, Var),
    ray_out: (Var, Var),
}

impl ViewGainNet {
    /// A fresh model initialised from `seed`.
    pub fn new(config: ViewGainConfig, seed: u64) -> Result<Self, LearnError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = ParamSet::new();
        let mut convs = Vec::new();
        let specs = conv_specs(&config);
        for (k, spec) in specs.iter().enumerate() {
            let bound = 1.0 / ((spec.c_in * 9) as f32).sqrt();
            let w = params.uniform(
                &format!("conv{k}.weight"),
                &[spec.c_out, spec.c_in, 3, 3],
                bound,
                &mut rng,
            )?;
            let b = params.uniform(&format!("conv{k}.bias"), &[spec.c_out], bound, &mut rng)?;
            convs.push((w, b));
        }
        let features = ray_features(&config);
        let bound = 1.0 / (features as f32).sqrt();
        let ray_hidden = (
            params.uniform("ray.0.weight", &[features, config.hidden], bound, &mut rng)?,
            params.uniform("ray.0.bias", &[config.hidden], bound, &mut rng)?,
        );
        let bound = 1.0 / (config.hidden as f32).sqrt();
        let ray_out = (
            params.uniform("ray.1.weight", &[config.hidden, 1], bound, &mut rng)?,
            // A view reveals a small share of its rays' footprints (most of what it sees is known or
            // outside): starting near 2 % keeps the first steps' errors in range.
            params.push(
                "ray.1.bias",
                Tensor::new(&[INITIAL_SHARE_LOGIT], &Device::Cpu)?,
            )?,
        );
        Ok(Self {
            config,
            params,
            convs,
            ray_hidden,
            ray_out,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ViewGainConfig {
        &self.config
    }

    /// The trainable parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// Predicted gains (candidates,), in cells.
    pub fn forward(&self, batch: &ViewGainBatch) -> Result<Tensor, LearnError> {
        let dev = &Device::Cpu;
        let maps = batch.maps();
        let rays = batch.footprint_cells.len();
        let fan = self.config.fan.rays();
        if maps == 0 || rays != batch.candidates * fan || batch.rows.len() != rays * PLANES {
            return Err(LearnError::Data(format!(
                "a batch of {maps} maps, {} candidates, {rays} rays and {} lookups does not fit together",
                batch.candidates,
                batch.rows.len()
            )));
        }
        let mut h = Tensor::from_slice(
            &batch.inputs,
            (maps, GAIN_INPUT_CHANNELS, INPUT_ROWS, INPUT_COLS),
            dev,
        )?;
        for (spec, (w, b)) in conv_specs(&self.config).iter().zip(&self.convs) {
            h = spec.forward(&h, w.as_tensor(), b.as_tensor())?.relu()?;
        }
        let c = h.dim(1)?;
        // (maps, pixels, channels) with a zero row per map for lookups outside the region.
        let table = h.flatten_from(2)?.transpose(1, 2)?;
        let table = Tensor::cat(&[&table, &Tensor::zeros((maps, 1, c), DType::F32, dev)?], 1)?
            .reshape((maps * (FEATURE_PIXELS + 1), c))?;
        let rows = Tensor::from_slice(&batch.rows, batch.rows.len(), dev)?;
        let looked_up = table.index_select(&rows, 0)?.reshape((rays, PLANES * c))?;
        let geometry = Tensor::from_slice(&batch.geometry, (rays, RAY_GEOMETRY_LEN), dev)?;
        let x = Tensor::cat(&[&looked_up, &geometry], 1)?;
        let hidden = x
            .matmul(self.ray_hidden.0.as_tensor())?
            .broadcast_add(self.ray_hidden.1.as_tensor())?
            .relu()?;
        let logit = hidden
            .matmul(self.ray_out.0.as_tensor())?
            .broadcast_add(self.ray_out.1.as_tensor())?
            .squeeze(D::Minus1)?;
        let share = (logit.neg()?.exp()? + 1.0)?.recip()?;
        let footprint = Tensor::from_slice(&batch.footprint_cells, rays, dev)?;
        Ok((share * footprint)?
            .reshape((batch.candidates, fan))?
            .sum(1)?)
    }

    /// The mean squared error of the predicted gains against `targets` (cells), in units of
    /// `gain_unit_cells`, as a tensor to backpropagate.
    pub fn loss(&self, batch: &ViewGainBatch, targets: &[f32]) -> Result<Tensor, LearnError> {
        if targets.len() != batch.candidates {
            return Err(LearnError::Data(format!(
                "{} targets for {} candidates",
                targets.len(),
                batch.candidates
            )));
        }
        let predicted = self.forward(batch)?;
        let t = Tensor::from_slice(targets, targets.len(), &Device::Cpu)?;
        let unit = f64::from(self.config.gain_unit_cells);
        Ok(((predicted - t)? / unit)?.sqr()?.mean_all()?)
    }

    /// Weights under names with a prefix.
    pub fn named_tensors(&self, prefix: &str) -> Vec<(String, Tensor)> {
        self.params.named_tensors(prefix)
    }

    /// Restores what [`Self::named_tensors`] wrote.
    pub fn assign_from(
        &self,
        tensors: &std::collections::HashMap<String, Tensor>,
        prefix: &str,
        path: &Path,
    ) -> Result<(), LearnError> {
        self.params.assign_from(tensors, prefix, path)
    }

    /// Saves the weights to a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        save_tensors(self.named_tensors(""), path)
    }

    /// Loads weights written by [`Self::save`] (same configuration).
    pub fn load_weights(&self, path: &Path) -> Result<(), LearnError> {
        self.assign_from(&load_tensors(path)?, "", path)
    }
}

/// The convolutions: 3 x 3, padding 1, the first at stride 2 (the feature grid is half the input's size).
fn conv_specs(config: &ViewGainConfig) -> Vec<ConvSpec> {
    let mut specs = ConvSpec::stack(GAIN_INPUT_CHANNELS, &config.channels, 3, 1, 1);
    if let Some(first) = specs.first_mut() {
        first.stride = 2;
    }
    specs
}

/// Inputs of the per-ray MLP: the features at every plane, then the ray's geometry.
fn ray_features(config: &ViewGainConfig) -> usize {
    PLANES * config.channels.last().copied().unwrap_or(0) + RAY_GEOMETRY_LEN
}

/// A [`ViewGainNet`]'s weights for planning without candle.
#[derive(Clone, Debug)]
pub struct ViewGainWeights {
    convs: Vec<PackedConv>,
    channels: usize,
    hidden: usize,
    /// `[feature][hidden]`, as in the graph.
    hidden_weight: Vec<f32>,
    hidden_bias: Vec<f32>,
    out_weight: Vec<f32>,
    out_bias: f32,
}

impl ViewGainWeights {
    /// The network's current weights.
    pub fn of(net: &ViewGainNet) -> Result<Self, LearnError> {
        let mut convs = Vec::new();
        for (spec, (w, b)) in conv_specs(&net.config).iter().zip(&net.convs) {
            let bias: Vec<f32> = b.as_tensor().to_vec1()?;
            convs.push(spec.pack(w.as_tensor(), &bias)?);
        }
        let flat = |v: &Var| -> Result<Vec<f32>, LearnError> {
            Ok(v.as_tensor().flatten_all()?.to_vec1()?)
        };
        Ok(Self {
            convs,
            channels: net.config.channels.last().copied().unwrap_or(0),
            hidden: net.config.hidden,
            hidden_weight: flat(&net.ray_hidden.0)?,
            hidden_bias: flat(&net.ray_hidden.1)?,
            out_weight: flat(&net.ray_out.0)?,
            out_bias: flat(&net.ray_out.1)?.first().copied().unwrap_or(0.0),
        })
    }

    /// The feature tables of a map: per plane, `[pixel][hidden]` of the first MLP layer's share of that
    /// plane's features (the zero row last), so a ray adds four rows instead of multiplying its features.
    pub fn tables(&self, input: &[u8]) -> Result<Vec<f32>, LearnError> {
        if input.len() != GAIN_INPUT_LEN {
            return Err(LearnError::Data(format!(
                "a map input of {} values, the network's {GAIN_INPUT_LEN}",
                input.len()
            )));
        }
        let pixels = INPUT_ROWS * INPUT_COLS;
        // [row][col][channel] for the direct kernel.
        let mut x = vec![0.0f32; GAIN_INPUT_LEN];
        for p in 0..pixels {
            for ch in 0..GAIN_INPUT_CHANNELS {
                x[p * GAIN_INPUT_CHANNELS + ch] = f32::from(input[ch * pixels + p]) / 255.0;
            }
        }
        let (features, _, _) = with_wide_vectors(|| {
            let (mut x, mut rows, mut cols) = (x, INPUT_ROWS, INPUT_COLS);
            for conv in &self.convs {
                let (mut y, r, c) = conv.forward(&x, rows, cols);
                y.iter_mut().for_each(|v| *v = v.max(0.0));
                (x, rows, cols) = (y, r, c);
            }
            (x, rows, cols)
        });
        let (c, hd) = (self.channels, self.hidden);
        let mut tables = vec![0.0f32; PLANES * (FEATURE_PIXELS + 1) * hd];
        for plane in 0..PLANES {
            let table = &mut tables[plane * (FEATURE_PIXELS + 1) * hd..];
            for (p, f) in features.chunks_exact(c).enumerate().take(FEATURE_PIXELS) {
                let row = &mut table[p * hd..(p + 1) * hd];
                for (k, &v) in f.iter().enumerate() {
                    let w = &self.hidden_weight[(plane * c + k) * hd..(plane * c + k + 1) * hd];
                    for (r, &w) in row.iter_mut().zip(w) {
                        *r += v * w;
                    }
                }
            }
        }
        Ok(tables)
    }

    /// The predicted gain of a candidate, in cells, from a map's [`Self::tables`].
    pub fn gain(&self, tables: &[f32], lookups: &ViewRayLookups) -> f32 {
        let hd = self.hidden;
        let geometry_at = PLANES * self.channels;
        let mut gain = 0.0f32;
        let mut h = vec![0.0f32; hd];
        for ray in 0..lookups.footprint_cells.len() {
            h.copy_from_slice(&self.hidden_bias);
            for plane in 0..PLANES {
                let p = lookups.pixels[ray * PLANES + plane] as usize;
                let row = &tables[(plane * (FEATURE_PIXELS + 1) + p) * hd..][..hd];
                h.iter_mut().zip(row).for_each(|(a, b)| *a += b);
            }
            for (j, &g) in lookups.geometry[ray * RAY_GEOMETRY_LEN..][..RAY_GEOMETRY_LEN]
                .iter()
                .enumerate()
            {
                let w = &self.hidden_weight[(geometry_at + j) * hd..][..hd];
                h.iter_mut().zip(w).for_each(|(a, w)| *a += g * w);
            }
            let logit = self.out_bias
                + h.iter()
                    .zip(&self.out_weight)
                    .map(|(a, w)| a.max(0.0) * w)
                    .sum::<f32>();
            gain += lookups.footprint_cells[ray] / (1.0 + (-logit).exp());
        }
        gain
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::view_gain_input::{gain_input_from_map, RegionFrame};
    use vpush_map::{MapConfig, OccupancyHeightMap};
    use vpush_sim::{CameraConfig, THREE_P_VIEWS};

    #[test]
    fn the_planning_arithmetic_agrees_with_the_training_graph() {
        let net = ViewGainNet::new(ViewGainConfig::default(), 3).expect("net");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let r = map.evaluation_region();
        for row in r.row_begin..r.row_begin + 60 {
            for col in r.col_begin + 100..r.col_begin + 180 {
                let i = map.grid().index(row, col);
                map.observe_cell(i, if col < r.col_begin + 120 { 0.12 } else { 0.0 }, 1);
            }
        }
        let input = gain_input_from_map(&map);
        let frame = RegionFrame::of_map(&map);
        let camera = CameraConfig::default();
        let mut batch = ViewGainBatch::default();
        let at = batch.push_map(&input).expect("map");
        let lookups: Vec<_> = THREE_P_VIEWS
            .iter()
            .map(|pose| {
                frame
                    .lookups(&camera, pose, net.config().fan)
                    .expect("lookups")
            })
            .collect();
        for l in &lookups {
            batch.push_candidate(at, l);
        }
        let graph: Vec<f32> = net
            .forward(&batch)
            .expect("forward")
            .to_vec1()
            .expect("vec");
        let weights = ViewGainWeights::of(&net).expect("weights");
        let tables = weights.tables(&input).expect("tables");
        for (l, g) in lookups.iter().zip(&graph) {
            let direct = weights.gain(&tables, l);
            assert!(*g > 0.0, "a view of the board predicts some gain");
            assert!(
                (direct - g).abs() <= 1e-4 * g.abs().max(1.0),
                "direct {direct} against graph {g}"
            );
        }
    }
}
