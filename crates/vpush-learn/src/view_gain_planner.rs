//! The learned viewpoint planner: the view-gain predictor's gain for every unvisited candidate, or the view
//! ranker's score of it over the ray walk's scores, the prediction and the pose; the best one taken (greedy, as
//! the oracle is, on what the map says instead of what the simulator shows).

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use vpush_views::{
    best_by, open_candidates, GainConfig, PlanContext, PlanError, PlannedView, ViewpointPlanner,
};

use vpush_map::OccupancyHeightMap;
use vpush_sim::CameraConfig;

use crate::view_gain_input::{
    gain_input_from_map, pose_of_values, pose_values, ProbeFan, RegionFrame, GAIN_INPUT_LEN,
};
use crate::{ranker_inputs, Ranker, RankerManifest, WalkScorer};
use crate::{LearnError, ViewGainConfig, ViewGainNet, ViewGainValidation, ViewGainWeights};

/// What `view-gain.json` beside the weights records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewGainManifest {
    /// The architecture (and the schedule it was trained with).
    pub net: ViewGainConfig,
    /// The shipped weights on the validation split.
    pub validation: ViewGainValidation,
    /// How the weights were made (command, data, seeds, git revision, wall time, ...).
    pub provenance: serde_json::Value,
}

/// The manifest's file name.
pub const VIEW_GAIN_MANIFEST_FILE: &str = "view-gain.json";
/// The weights' file name.
pub const VIEW_GAIN_NET_FILE: &str = "view-gain.safetensors";

/// Greedy planning on predicted gains, or, when the model directory has a ranker, on the ranker's scores of
/// the ray walk's scores, the predicted gains and the poses.
#[derive(Clone, Debug)]
pub struct ViewGainPlanner {
    weights: Arc<ViewGainWeights>,
    fan: ProbeFan,
    blind: bool,
    ranker: Option<Arc<RankedWalk>>,
}

/// The ranker and the walks that give its inputs.
#[derive(Debug)]
struct RankedWalk {
    ranker: Ranker,
    walk: WalkScorer,
}

impl ViewGainPlanner {
    /// A planner with a network's current weights.
    pub fn new(net: &ViewGainNet) -> Result<Self, LearnError> {
        Ok(Self {
            weights: Arc::new(ViewGainWeights::of(net)?),
            fan: net.config().fan,
            blind: false,
            ranker: None,
        })
    }

    /// Plans on `ranker`'s scores, its walk at `gain`'s hidden-surface rate (the planners' probe-ray
    /// configuration) with `walk_rays` probe rays across and down the image (those the ranker was trained on).
    pub fn with_ranker(mut self, ranker: Ranker, gain: &GainConfig, walk_rays: [u32; 2]) -> Self {
        self.ranker = Some(Arc::new(RankedWalk {
            ranker,
            walk: WalkScorer::new(gain, walk_rays),
        }));
        self
    }

    /// Whether it plans on a ranker.
    pub fn has_ranker(&self) -> bool {
        self.ranker.is_some()
    }

    /// The same network with its map input zeroed: the ablation that measures what the map is worth
    /// ("learned-blind").
    pub fn blind(mut self) -> Self {
        self.blind = true;
        self
    }

    /// Loads `view-gain.json` and `view-gain.safetensors` from a model directory, and its `ranker.json` where
    /// there is one (its walk at `gain`'s hidden-surface rate, with the rays the ranker was trained on).
    pub fn load(dir: &Path, gain: &GainConfig) -> Result<Self, LearnError> {
        let planner = Self::load_network(dir)?;
        Ok(match RankerManifest::load(dir)? {
            Some(manifest) => planner.with_ranker(manifest.ranker, gain, manifest.config.walk_rays),
            None => planner,
        })
    }

    /// Loads the network of a model directory alone (planning on its predicted gains, any ranker left out).
    pub fn load_network(dir: &Path) -> Result<Self, LearnError> {
        let path = dir.join(VIEW_GAIN_MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
        let manifest: ViewGainManifest =
            serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(&path, e))?;
        let net = ViewGainNet::new(manifest.net, 0)?;
        net.load_weights(&dir.join(VIEW_GAIN_NET_FILE))?;
        Self::new(&net)
    }

    /// The predicted gains of candidate poses (x, y, z, yaw, pitch) on a stored map input, looked up with
    /// `camera` in `frame` (the input zeroed if the planner is blind).
    pub(crate) fn gains_of_poses(
        &self,
        input: &[u8],
        frame: &RegionFrame,
        camera: &CameraConfig,
        poses: &[[f32; 5]],
    ) -> Result<Vec<f32>, LearnError> {
        let zeroed;
        let input = if self.blind {
            zeroed = vec![0; GAIN_INPUT_LEN];
            &zeroed
        } else {
            input
        };
        let tables = self.weights.tables(input)?;
        poses
            .iter()
            .map(|pose| {
                let lookups = frame.lookups(camera, &pose_of_values(pose), self.fan)?;
                Ok(self.weights.gain(&tables, &lookups))
            })
            .collect()
    }

    /// The predicted gain of every open candidate of a planning step (in `open`'s order).
    pub fn predicted_gains(
        &self,
        context: &PlanContext<'_>,
        open: &[usize],
    ) -> Result<Vec<f32>, LearnError> {
        let input = if self.blind {
            vec![0; GAIN_INPUT_LEN]
        } else {
            gain_input_from_map(context.map)
        };
        let tables = self.weights.tables(&input)?;
        let frame = RegionFrame::of_map(context.map);
        open.iter()
            .map(|&i| {
                let lookups =
                    frame.lookups(context.camera, &context.candidates[i].pose, self.fan)?;
                Ok(self.weights.gain(&tables, &lookups))
            })
            .collect()
    }
}

impl ViewGainPlanner {
    /// What the planner ranks `open`'s candidates by: the ranker's scores, or without one the predicted gains.
    /// Blind, the walks run on a map that has observed nothing, as the network's input is zeroed.
    pub fn scores(
        &self,
        context: &PlanContext<'_>,
        open: &[usize],
    ) -> Result<Vec<f32>, LearnError> {
        let predicted = self.predicted_gains(context, open)?;
        let Some(ranked) = &self.ranker else {
            return Ok(predicted);
        };
        let walk = self.walk_scores(ranked, context, open)?;
        Ok(ranked.scores(context, open, &walk, &predicted))
    }

    /// The planner's scores of `open`'s candidates given their walk scores on the step's map, walked with
    /// `walk_rays` probe rays, so a caller that walked them already does not walk them twice. The walk is the
    /// planner's own only when it has a ranker trained on that many rays and is not blind (whose walks run on
    /// an empty map); otherwise it scores as [`Self::scores`] does. A walk of another length than `open` is
    /// the caller's error.
    pub fn scores_with_walk(
        &self,
        context: &PlanContext<'_>,
        open: &[usize],
        walk: &[[f32; vpush_formats::WALK_SCORES]],
        walk_rays: [u32; 2],
    ) -> Result<Vec<f32>, LearnError> {
        match &self.ranker {
            Some(ranked) if !self.blind && ranked.walk.rays() == walk_rays => {
                if walk.len() != open.len() {
                    return Err(LearnError::Data(format!(
                        "{} walk scores for {} candidates",
                        walk.len(),
                        open.len()
                    )));
                }
                let predicted = self.predicted_gains(context, open)?;
                Ok(ranked.scores(context, open, walk, &predicted))
            }
            _ => self.scores(context, open),
        }
    }

    /// The walk rays per image axis the ranker was trained on, if the planner has a ranker.
    pub fn walk_rays(&self) -> Option<[u32; 2]> {
        self.ranker.as_ref().map(|r| r.walk.rays())
    }

    /// The ranker's walk scores of `open`'s candidates (on an empty map when blind).
    fn walk_scores(
        &self,
        ranked: &RankedWalk,
        context: &PlanContext<'_>,
        open: &[usize],
    ) -> Result<Vec<[f32; vpush_formats::WALK_SCORES]>, LearnError> {
        let blank;
        let walk = if self.blind {
            blank = OccupancyHeightMap::new(context.map.config().clone())?;
            let blind_context = PlanContext {
                map: &blank,
                current: context.current,
                camera: context.camera,
                candidates: context.candidates,
                visited: context.visited,
                step: context.step,
                observation: context.observation,
                world: None,
            };
            ranked.walk.scores(&blind_context, open)
        } else {
            ranked.walk.scores(context, open)
        }?;
        Ok(walk)
    }
}

impl RankedWalk {
    /// The ranker's scores of `open`'s candidates from their inputs: the walk's scores, the network's
    /// predictions, the poses and the step.
    fn scores(
        &self,
        context: &PlanContext<'_>,
        open: &[usize],
        walk: &[[f32; vpush_formats::WALK_SCORES]],
        predicted: &[f32],
    ) -> Vec<f32> {
        let poses: Vec<[f32; 5]> = open
            .iter()
            .map(|&i| pose_values(&context.candidates[i].pose))
            .collect();
        let inputs = ranker_inputs(walk, predicted, &poses, context.step);
        self.ranker.scores(&inputs)
    }
}

impl ViewpointPlanner for ViewGainPlanner {
    fn name(&self) -> &str {
        if self.blind {
            "learned-blind"
        } else {
            "learned"
        }
    }

    fn plan(&mut self, context: &PlanContext<'_>) -> Result<PlannedView, PlanError> {
        let open = open_candidates(context);
        let scores = self
            .scores(context, &open)
            .map_err(|e| PlanError::Planner(e.to_string()))?;
        best_by(context, &open, &scores)
    }
}
