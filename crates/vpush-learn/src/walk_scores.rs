//! The ray walk's scores of every open candidate, the map inputs of the view ranker: GMC's local gain with three
//! hidden-surface rates (how much the ranking depends on what unknown space may hide is itself worth learning),
//! GMC's utility, RSE's score and the coverage blocks. `vpush dataset views` records them beside each label,
//! and the planner computes the same ones when it plans.

use vpush_formats::WALK_SCORES;
use vpush_views::{score_views, GainConfig, Gmc, PlanContext, ViewRays};

/// The hidden-surface rates of the second and third walk, per metre: none (a ray sees as far as the known map
/// lets it) and a mean free path of 6.7 cm (the ray walks only the first objects' gaps).
const NO_HIDDEN_PER_M: f32 = 0.0;
const DENSE_HIDDEN_PER_M: f32 = 15.0;

/// The walks' configurations, from the planner's probe-ray configuration.
#[derive(Clone, Debug)]
pub struct WalkScorer {
    gmc: Gmc,
    default: GainConfig,
    no_hidden: GainConfig,
    dense_hidden: GainConfig,
}

impl WalkScorer {
    /// Walks with `gain`'s probe rays (the candidates' own rays), at its hidden-surface rate and the two others.
    pub fn new(gain: &GainConfig) -> Self {
        Self {
            gmc: Gmc::new(gain.clone()),
            default: gain.clone(),
            no_hidden: GainConfig {
                hidden_surface_per_m: NO_HIDDEN_PER_M,
                ..gain.clone()
            },
            dense_hidden: GainConfig {
                hidden_surface_per_m: DENSE_HIDDEN_PER_M,
                ..gain.clone()
            },
        }
    }

    /// Each of `open`'s candidates' scores, in `vpush_formats::WALK_SCORE_NAMES`' order.
    pub fn scores(&self, context: &PlanContext<'_>, open: &[usize]) -> Vec<[f32; WALK_SCORES]> {
        let rays: Vec<&ViewRays> = open.iter().map(|&i| &context.candidates[i].rays).collect();
        let main = score_views(context.map, &rays, &self.default, true);
        let no_hidden = score_views(context.map, &rays, &self.no_hidden, false);
        let dense_hidden = score_views(context.map, &rays, &self.dense_hidden, false);
        let covered: Vec<f32> = main.iter().map(|s| s.covered.len() as f32).collect();
        let revealed_and_rse: Vec<(f32, f32)> = main.iter().map(|s| (s.revealed, s.rse)).collect();
        let utility = self.gmc.utilities_of(main, context.map.grid().cell_count());
        let open_count = open.len() as f32;
        (0..open.len())
            .map(|k| {
                [
                    revealed_and_rse[k].0,
                    no_hidden[k].revealed,
                    dense_hidden[k].revealed,
                    utility[k] * open_count,
                    revealed_and_rse[k].1,
                    covered[k],
                ]
            })
            .collect()
    }
}
