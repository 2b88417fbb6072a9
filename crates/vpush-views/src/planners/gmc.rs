//! GMC, global generalised maximum coverage (Pan, Hu, Wei 2023): local information gain blended 50/50 with
//! each view's share of a global maximum-coverage assignment of the unknown cells over the candidate set
//! (docs/reference.md). The coverage is the classic greedy (1 - 1/e) algorithm, lazily evaluated,
//! instead of the reference's Gurobi ILP.

use std::collections::BinaryHeap;

use crate::gain::score_views;
use crate::planner::{best_by, open_candidates};
use crate::{GainConfig, PlanContext, PlanError, PlannedView, ViewScore, ViewpointPlanner};

/// The GMC planner.
#[derive(Clone, Debug)]
pub struct Gmc {
    gain: GainConfig,
    /// Weight of the local gain; the rest goes to the global coverage share (0.5 in the reference).
    pub local_weight: f32,
}

impl Gmc {
    /// GMC with a probe configuration.
    pub fn new(gain: GainConfig) -> Self {
        Self {
            gain,
            local_weight: 0.5,
        }
    }

    /// GMC's utility of each of `open`'s candidates (in its order): what `plan` maximises, for analyses and
    /// for planners that build on it.
    pub fn utilities(&self, context: &PlanContext<'_>, open: &[usize]) -> Vec<f32> {
        let rays: Vec<_> = open.iter().map(|&i| &context.candidates[i].rays).collect();
        let scores = score_views(context.map, &rays, &self.gain, true);
        self.utilities_of(scores, context.map.grid().cell_count())
    }

    /// The utilities of views already scored with this planner's gain configuration and their covered blocks
    /// (which it takes), on a map of `cell_count` cells.
    pub fn utilities_of(&self, mut scores: Vec<ViewScore>, cell_count: usize) -> Vec<f32> {
        let sets: Vec<Vec<u32>> = scores
            .iter_mut()
            .map(|s| std::mem::take(&mut s.covered))
            .collect();
        let cover = greedy_max_coverage(&sets, cell_count);
        let local_sum: f32 = scores.iter().map(|s| s.revealed).sum();
        let cover_sum: usize = cover.iter().sum();
        scores
            .iter()
            .zip(&cover)
            .map(|(s, &c)| {
                let local = if local_sum > 0.0 {
                    s.revealed / local_sum
                } else {
                    0.0
                };
                let global = if cover_sum > 0 {
                    c as f32 / cover_sum as f32
                } else {
                    0.0
                };
                self.local_weight * local + (1.0 - self.local_weight) * global
            })
            .collect()
    }
}

/// Greedy maximum coverage: how many still-uncovered cells each set adds when it is picked (0 for sets never
/// picked). `sets` are sorted cell lists.
pub fn greedy_max_coverage(sets: &[Vec<u32>], cell_count: usize) -> Vec<usize> {
    let mut covered = vec![false; cell_count];
    let mut gained = vec![0usize; sets.len()];
    // Lazy greedy: upper bounds in a max-heap, re-evaluated when popped (gains only shrink).
    let mut heap: BinaryHeap<(usize, std::cmp::Reverse<usize>)> = sets
        .iter()
        .enumerate()
        .map(|(i, s)| (s.len(), std::cmp::Reverse(i)))
        .collect();
    while let Some((bound, std::cmp::Reverse(i))) = heap.pop() {
        if bound == 0 {
            break;
        }
        let fresh = sets[i].iter().filter(|&&c| !covered[c as usize]).count();
        if heap.peek().is_none_or(|&(next, _)| fresh >= next) {
            if fresh == 0 {
                break;
            }
            for &c in &sets[i] {
                covered[c as usize] = true;
            }
            gained[i] = fresh;
        } else {
            heap.push((fresh, std::cmp::Reverse(i)));
        }
    }
    gained
}

impl ViewpointPlanner for Gmc {
    fn name(&self) -> &str {
        "gmc"
    }

    fn plan(&mut self, context: &PlanContext<'_>) -> Result<PlannedView, PlanError> {
        let open = open_candidates(context);
        let utility = self.utilities(context, &open);
        best_by(context, &open, &utility)
    }
}

#[cfg(test)]
mod tests {
    use super::greedy_max_coverage;

    #[test]
    fn greedy_coverage_picks_the_big_set_then_what_it_leaves() {
        let sets = vec![vec![0, 1, 2, 3], vec![2, 3, 4], vec![4], vec![0, 1]];
        // Picks set 0 (4 new), then set 1 or 2 (1 new each: cell 4); set 1 comes first on the tie.
        let gained = greedy_max_coverage(&sets, 5);
        assert_eq!(gained.iter().sum::<usize>(), 5);
        assert_eq!(gained[0], 4);
        assert_eq!(gained[3], 0);
    }
}
