//! The learned viewpoint planner: the view-gain predictor's gain for every unvisited candidate, the best one
//! taken (greedy, as the oracle is, on what the map says instead of what the simulator shows).

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use vpush_views::{
    best_by, open_candidates, PlanContext, PlanError, PlannedView, ViewpointPlanner,
};

use crate::view_gain_input::{gain_input_from_map, ProbeFan, RegionFrame, GAIN_INPUT_LEN};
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

/// Greedy planning on predicted gains.
#[derive(Clone, Debug)]
pub struct ViewGainPlanner {
    weights: Arc<ViewGainWeights>,
    fan: ProbeFan,
    blind: bool,
}

impl ViewGainPlanner {
    /// A planner with a network's current weights.
    pub fn new(net: &ViewGainNet) -> Result<Self, LearnError> {
        Ok(Self {
            weights: Arc::new(ViewGainWeights::of(net)?),
            fan: net.config().fan,
            blind: false,
        })
    }

    /// The same network with its map input zeroed: the ablation that measures what the map is worth
    /// ("learned-blind").
    pub fn blind(mut self) -> Self {
        self.blind = true;
        self
    }

    /// Loads `view-gain.json` and `view-gain.safetensors` from a model directory.
    pub fn load(dir: &Path) -> Result<Self, LearnError> {
        let path = dir.join(VIEW_GAIN_MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
        let manifest: ViewGainManifest =
            serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(&path, e))?;
        let net = ViewGainNet::new(manifest.net, 0)?;
        net.load_weights(&dir.join(VIEW_GAIN_NET_FILE))?;
        Self::new(&net)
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
        let gains = self
            .predicted_gains(context, &open)
            .map_err(|e| PlanError::Planner(e.to_string()))?;
        best_by(context, &open, &gains)
    }
}
