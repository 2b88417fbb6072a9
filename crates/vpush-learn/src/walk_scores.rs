//! The ray walk's scores of every open candidate, the map inputs of the view ranker: GMC's local gain with three
//! hidden-surface rates (how much the ranking depends on what unknown space may hide is itself worth learning),
//! GMC's utility, RSE's score and the coverage blocks. `vpush dataset views` records them beside each label,
//! and the planner computes the same ones when it plans.

use vpush_formats::WALK_SCORES;
use vpush_views::{score_views_at_rates, GainConfig, Gmc, PlanContext, PlanError, ViewRays};

/// The hidden-surface rates scored besides the configured one, per metre: none (a ray sees as far as the known
/// map lets it) and a mean free path of 6.7 cm (the ray walks only the first objects' gaps).
const OTHER_HIDDEN_PER_M: [f32; 2] = [0.0, 15.0];

/// The walk's configuration, from the planner's probe-ray configuration.
#[derive(Clone, Debug)]
pub struct WalkScorer {
    gmc: Gmc,
    gain: GainConfig,
    /// Whether the walk probes with the candidates' own rays (then they are not built again).
    candidate_rays: bool,
}

impl WalkScorer {
    /// Walks at `gain`'s hidden-surface rate and the two others, with `walk_rays` probe rays across and down
    /// the image (`gain`'s own, those of the candidates, or others built from the candidates' poses).
    pub fn new(gain: &GainConfig, walk_rays: [u32; 2]) -> Self {
        let walk = GainConfig {
            rays_x: walk_rays[0],
            rays_y: walk_rays[1],
            ..gain.clone()
        };
        Self {
            gmc: Gmc::new(walk.clone()),
            candidate_rays: walk == *gain,
            gain: walk,
        }
    }

    /// The probe rays across and down the image.
    pub fn rays(&self) -> [u32; 2] {
        [self.gain.rays_x, self.gain.rays_y]
    }

    /// Each of `open`'s candidates' scores, in `vpush_formats::WALK_SCORE_NAMES`' order.
    pub fn scores(
        &self,
        context: &PlanContext<'_>,
        open: &[usize],
    ) -> Result<Vec<[f32; WALK_SCORES]>, PlanError> {
        let built: Vec<ViewRays>;
        let rays: Vec<&ViewRays> = if self.candidate_rays {
            open.iter().map(|&i| &context.candidates[i].rays).collect()
        } else {
            built = open
                .iter()
                .map(|&i| ViewRays::new(context.camera, &context.candidates[i].pose, &self.gain))
                .collect::<Result<_, _>>()?;
            built.iter().collect()
        };
        let (main, other_rates): (Vec<_>, Vec<_>) =
            score_views_at_rates(context.map, &rays, &self.gain, true, OTHER_HIDDEN_PER_M)
                .into_iter()
                .unzip();
        let covered: Vec<f32> = main.iter().map(|s| s.covered.len() as f32).collect();
        let revealed_and_rse: Vec<(f32, f32)> = main.iter().map(|s| (s.revealed, s.rse)).collect();
        let utility = self.gmc.utilities_of(main, context.map.grid().cell_count());
        let open_count = open.len() as f32;
        Ok((0..open.len())
            .map(|k| {
                [
                    revealed_and_rse[k].0,
                    other_rates[k][0],
                    other_rates[k][1],
                    utility[k] * open_count,
                    revealed_and_rse[k].1,
                    covered[k],
                ]
            })
            .collect())
    }
}
