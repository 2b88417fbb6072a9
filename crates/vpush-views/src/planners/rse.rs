//! RSE, rear side entropy (Isler et al. 2016): the greedy view whose rays see the most visibility-weighted
//! entropy in unknown runs right in front of known surfaces (docs/reference.md, ported to 2.5D).

use crate::gain::score_views;
use crate::planner::{best_by, open_candidates};
use crate::{GainConfig, PlanContext, PlanError, PlannedView, ViewpointPlanner};

/// The RSE planner.
pub struct Rse {
    gain: GainConfig,
}

impl Rse {
    /// RSE with a probe configuration.
    pub fn new(gain: GainConfig) -> Self {
        Self { gain }
    }
}

impl ViewpointPlanner for Rse {
    fn name(&self) -> &str {
        "rse"
    }

    fn plan(&mut self, context: &PlanContext<'_>) -> Result<PlannedView, PlanError> {
        let open = open_candidates(context);
        let rays: Vec<_> = open.iter().map(|&i| &context.candidates[i].rays).collect();
        let scores: Vec<f32> = score_views(context.map, &rays, &self.gain, false)
            .iter()
            .map(|s| s.rse)
            .collect();
        best_by(context, &open, &scores)
    }
}
