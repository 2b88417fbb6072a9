//! Random: a uniformly chosen unvisited candidate (the candidates are a uniform sample of the reachable
//! action space).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::planner::open_candidates;
use crate::{PlanContext, PlanError, PlannedView, ViewpointPlanner};

/// Uniform choice among the open candidates.
pub struct RandomPlanner {
    rng: ChaCha8Rng,
}

impl RandomPlanner {
    /// A random planner; `reset` reseeds it per episode.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl ViewpointPlanner for RandomPlanner {
    fn name(&self) -> &str {
        "random"
    }

    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0F5A_4D0A_u64);
    }

    fn plan(&mut self, context: &PlanContext<'_>) -> Result<PlannedView, PlanError> {
        let open = open_candidates(context);
        if open.is_empty() {
            return Err(PlanError::Exhausted(
                "every candidate view has been visited",
            ));
        }
        let i = open[self.rng.random_range(0..open.len())];
        Ok(PlannedView {
            pose: context.candidates[i].pose,
            candidate: Some(i),
        })
    }
}
