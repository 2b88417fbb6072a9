//! Choosing one push among the proposals: the scorers behind one trait.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_map::OccupancyHeightMap;

use crate::{PushError, PushProposal};

/// Picks the push to execute.
pub trait PushScorer: Send {
    /// Short name used in reports ("random", "learned").
    fn name(&self) -> &str;
    /// Called before each episode with its seed, so an episode is reproducible on its own.
    fn reset(&mut self, _seed: u64) {}
    /// The index of the chosen proposal (`proposals` is never empty).
    fn choose(
        &mut self,
        map: &OccupancyHeightMap,
        proposals: &[PushProposal],
    ) -> Result<usize, PushError>;
}

/// The paper's baseline: a uniform choice among the same proposals.
#[derive(Clone, Debug)]
pub struct RandomPushScorer {
    rng: ChaCha8Rng,
}

impl RandomPushScorer {
    /// A scorer seeded with `seed` (reseeded per episode by `reset`).
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl PushScorer for RandomPushScorer {
    fn name(&self) -> &str {
        "random"
    }

    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0050_5553_4800);
    }

    fn choose(
        &mut self,
        _map: &OccupancyHeightMap,
        proposals: &[PushProposal],
    ) -> Result<usize, PushError> {
        if proposals.is_empty() {
            return Err(PushError::Scorer("no push proposals to choose from".into()));
        }
        Ok(self.rng.random_range(0..proposals.len()))
    }
}
