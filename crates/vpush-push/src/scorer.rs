//! Choosing one push among the proposals: the scorers behind one trait.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_map::OccupancyHeightMap;
use vpush_sim::ToolTipPose;

use crate::{PushError, PushProposal};

/// What a scorer sees when it chooses a push.
#[derive(Clone, Copy, Debug)]
pub struct PushContext<'a> {
    /// The map now.
    pub map: &'a OccupancyHeightMap,
    /// The proposals to choose from (those the arm can execute; never empty when a scorer is asked).
    pub proposals: &'a [PushProposal],
    /// The views the episode has taken since its initial 3P views, oldest first.
    pub views: &'a [ToolTipPose],
}

/// Picks the push to execute.
pub trait PushScorer: Send {
    /// Short name used in reports ("random", "learned").
    fn name(&self) -> &str;
    /// Called before each episode with its seed, so an episode is reproducible on its own.
    fn reset(&mut self, _seed: u64) {}
    /// The index of the chosen proposal (`proposals` is never empty), or `None` when the scorer judges no
    /// proposal worth pushing: the pipeline then stops pushing, as it does when no push can be executed.
    fn choose(&mut self, context: &PushContext<'_>) -> Result<Option<usize>, PushError>;
    /// Fractions of each proposal's length at which the scorer is also offered the push (none by default):
    /// a scorer that forecasts what a push uncovers can choose a shorter push that uncovers as much and moves
    /// less.
    fn shorter_pushes(&self) -> &[f32] {
        &[]
    }
}

/// A scorer that values every proposal, in the utility's units (a fraction of the evaluation region: h(M)
/// uncovered less what is disturbed), so that values of different scorers can be weighed against each other.
pub trait PushValue: Send {
    /// The value of every proposal, in proposal order.
    fn values(&mut self, context: &PushContext<'_>) -> Result<Vec<f32>, PushError>;

    /// Whether, after the last [`Self::values`], no proposal is worth pushing at all (by default never).
    fn declines(&self) -> bool {
        false
    }
}

/// The index of the largest value, the first of equal maxima (so the choice is deterministic); an error for
/// no values or a value that is not a number.
pub fn best_value(values: &[f32]) -> Result<usize, PushError> {
    if values.is_empty() {
        return Err(PushError::Scorer("no push proposals to choose from".into()));
    }
    if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
        return Err(PushError::Scorer(format!(
            "a proposal was valued {bad}, not a number to choose by"
        )));
    }
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    Ok(best)
}

/// Chooses by the weighted sum of several scorers' values: for example the push network's learned utility
/// (which knows which pushes stall or move little) plus the lookahead's forecast of what a push uncovers.
pub struct BlendedPushScorer {
    name: String,
    parts: Vec<(f32, Box<dyn PushValue>)>,
}

impl BlendedPushScorer {
    /// A blend named `name` of `(weight, scorer)` parts.
    pub fn new(
        name: impl Into<String>,
        parts: Vec<(f32, Box<dyn PushValue>)>,
    ) -> Result<Self, PushError> {
        if parts.is_empty() || parts.iter().any(|(w, _)| !w.is_finite()) {
            return Err(PushError::Scorer(
                "a blend needs at least one part, each with a finite weight".into(),
            ));
        }
        Ok(Self {
            name: name.into(),
            parts,
        })
    }
}

impl PushScorer for BlendedPushScorer {
    fn name(&self) -> &str {
        &self.name
    }

    fn choose(&mut self, context: &PushContext<'_>) -> Result<Option<usize>, PushError> {
        let proposals = context.proposals;
        let mut total = vec![0.0f32; proposals.len()];
        for (weight, part) in &mut self.parts {
            let values = part.values(context)?;
            if values.len() != proposals.len() {
                return Err(PushError::Scorer(format!(
                    "{} values for {} proposals",
                    values.len(),
                    proposals.len()
                )));
            }
            if part.declines() {
                return Ok(None);
            }
            for (t, v) in total.iter_mut().zip(values) {
                *t += *weight * v;
            }
        }
        best_value(&total).map(Some)
    }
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

    fn choose(&mut self, context: &PushContext<'_>) -> Result<Option<usize>, PushError> {
        let proposals = context.proposals;
        if proposals.is_empty() {
            return Err(PushError::Scorer("no push proposals to choose from".into()));
        }
        Ok(Some(self.rng.random_range(0..proposals.len())))
    }
}
