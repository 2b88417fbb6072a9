//! The largest connected unknown region of the evaluation region: where the planners are told to look.

use serde::{Deserialize, Serialize};

use crate::OccupancyHeightMap;

/// A 4-connected set of unknown cells.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnknownRegion {
    /// Number of cells.
    pub cell_count: usize,
    /// World xy of the centroid of the cell centres, metres.
    pub centroid_m: [f32; 2],
}

impl OccupancyHeightMap {
    /// The largest 4-connected unknown region inside the evaluation region with at least
    /// `min_unknown_region_cells` cells, or `None` when there is none (the reference code crashes there).
    ///
    /// Ties go to the region found first in row-major order, so the answer is deterministic.
    pub fn largest_unknown_region(&self) -> Option<UnknownRegion> {
        let rect = self.evaluation;
        let cols = rect.col_end - rect.col_begin;
        // Runs of unknown cells per row, joined by union-find where they overlap a run of the row above: the
        // cells are read once, in order, and only the runs are joined (0.25 ms a map with a flood fill of
        // cells, whose neighbour tests defeat branch prediction).
        let mut runs: Vec<Run> = Vec::new();
        let mut parent: Vec<usize> = Vec::new();
        let mut above = 0..0;
        let mut mask = vec![false; cols + 1];
        for r in 0..rect.row_end - rect.row_begin {
            let cells = self.grid.index(rect.row_begin + r, rect.col_begin)
                ..self.grid.index(rect.row_begin + r, rect.col_end);
            let (Some(counts), Some(log_odds)) = (
                self.observation_counts().get(cells.clone()),
                self.log_odds().get(cells),
            ) else {
                above = runs.len()..runs.len();
                continue;
            };
            let row_first = runs.len();
            // The row's unknown mask first (a branch-free loop the compiler vectorises), then its runs; the
            // mask's last entry stays false and ends the last run.
            for (unknown, (&count, &l)) in mask.iter_mut().zip(counts.iter().zip(log_odds)) {
                *unknown = self.counts_as_unknown_of(count, l);
            }
            let mut c = 0;
            while c < cols {
                if mask[c] {
                    let begin = c;
                    while mask[c] {
                        c += 1;
                    }
                    runs.push(Run {
                        row: r,
                        begin,
                        end: c,
                    });
                    parent.push(parent.len());
                }
                c += 1;
            }
            // Runs of both rows are sorted by column, so one merge pass finds every overlapping pair.
            let (mut a, mut b) = (above.start, row_first);
            while a < above.end && b < runs.len() {
                if runs[a].begin < runs[b].end && runs[b].begin < runs[a].end {
                    union(&mut parent, a, b);
                }
                if runs[a].end <= runs[b].end {
                    a += 1;
                } else {
                    b += 1;
                }
            }
            above = row_first..runs.len();
        }
        // Per component (by root): cells and exact integer sums of rows and columns. Components are compared in
        // the order of their first run, which is row-major order of their first cell.
        let mut totals: Vec<(usize, usize, usize)> = vec![(0, 0, 0); runs.len()];
        let mut listed = vec![false; runs.len()];
        let mut order = Vec::new();
        for (k, run) in runs.iter().enumerate() {
            let root = find(&mut parent, k);
            if !listed[root] {
                listed[root] = true;
                order.push(root);
            }
            let len = run.end - run.begin;
            let t = &mut totals[root];
            t.0 += len;
            t.1 += run.row * len;
            t.2 += (run.begin + run.end - 1) * len / 2;
        }
        let mut best: Option<(usize, usize, usize)> = None;
        for root in order {
            let t = totals[root];
            if t.0 >= self.config.min_unknown_region_cells && best.is_none_or(|b| t.0 > b.0) {
                best = Some(t);
            }
        }
        best.map(|(count, sum_r, sum_c)| {
            let g = &self.grid;
            let mean_row = rect.row_begin as f64 + sum_r as f64 / count as f64;
            let mean_col = rect.col_begin as f64 + sum_c as f64 / count as f64;
            let x = f64::from(g.x_min_m) + (mean_col + 0.5) * f64::from(g.cell_size_m);
            let y = f64::from(g.y_min_m) + (mean_row + 0.5) * f64::from(g.cell_size_m);
            UnknownRegion {
                cell_count: count,
                centroid_m: [x as f32, y as f32],
            }
        })
    }

    /// The centroid of the largest unknown region, or the centre of the evaluation region when none is left
    /// (a fully mapped shelf is a valid state, not an error).
    pub fn unknown_target_m(&self) -> [f32; 2] {
        self.largest_unknown_region().map_or_else(
            || {
                let [x0, x1] = self.config.evaluation_x_m;
                let [y0, y1] = self.config.evaluation_y_m;
                [0.5 * (x0 + x1), 0.5 * (y0 + y1)]
            },
            |r| r.centroid_m,
        )
    }
}

/// Unknown cells `begin..end` of a row of the evaluation region.
struct Run {
    row: usize,
    begin: usize,
    end: usize,
}

/// The root of `k`'s set, halving the path on the way.
fn find(parent: &mut [usize], mut k: usize) -> usize {
    while parent[k] != k {
        parent[k] = parent[parent[k]];
        k = parent[k];
    }
    k
}

/// Joins the sets of `a` and `b` under the smaller root.
fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        parent[ra.max(rb)] = ra.min(rb);
    }
}

#[cfg(test)]
mod tests {
    use crate::{MapConfig, OccupancyHeightMap};

    fn observe_all_but(map: &mut OccupancyHeightMap, keep_unknown: impl Fn(usize, usize) -> bool) {
        let rect = map.evaluation_region();
        for row in rect.row_begin..rect.row_end {
            for col in rect.col_begin..rect.col_end {
                if !keep_unknown(row, col) {
                    let i = map.grid().index(row, col);
                    map.observe_cell(i, 0.0, 1);
                }
            }
        }
    }

    #[test]
    fn a_fully_known_map_has_no_unknown_region_and_falls_back_to_the_centre() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        observe_all_but(&mut map, |_, _| false);
        assert_eq!(map.largest_unknown_region(), None);
        let [x, y] = map.unknown_target_m();
        assert!((x - 0.0).abs() < 1e-6 && (y - 0.895).abs() < 1e-6);
    }

    #[test]
    fn the_larger_of_two_blobs_wins_and_its_centroid_is_right() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        let r = map.evaluation_region();
        let small = |row: usize, col: usize| {
            row >= r.row_begin + 10
                && row < r.row_begin + 22
                && col >= r.col_begin + 10
                && col < r.col_begin + 22
        };
        let large = |row: usize, col: usize| {
            row >= r.row_begin + 100
                && row < r.row_begin + 130
                && col >= r.col_begin + 200
                && col < r.col_begin + 240
        };
        observe_all_but(&mut map, |row, col| small(row, col) || large(row, col));
        let region = map
            .largest_unknown_region()
            .expect("one region is large enough");
        assert_eq!(region.cell_count, 30 * 40);
        let [x, y] = map.grid().cell_centre(r.row_begin + 100, r.col_begin + 200);
        let expected = [x + 19.5 * 0.002, y + 14.5 * 0.002];
        assert!((region.centroid_m[0] - expected[0]).abs() < 1e-5);
        assert!((region.centroid_m[1] - expected[1]).abs() < 1e-5);
    }

    #[test]
    fn blobs_below_the_minimum_size_are_ignored() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        let r = map.evaluation_region();
        observe_all_but(&mut map, |row, col| {
            row < r.row_begin + 5 && col < r.col_begin + 5
        });
        assert_eq!(map.largest_unknown_region(), None);
    }

    /// The reference answer: a flood fill of cells in row-major order of their first cell.
    fn flood_fill_largest(
        unknown: &[bool],
        rows: usize,
        cols: usize,
        min: usize,
    ) -> Option<(usize, f64, f64)> {
        let mut seen = vec![false; rows * cols];
        let mut best: Option<(usize, f64, f64)> = None;
        for start in 0..rows * cols {
            if seen[start] || !unknown[start] {
                continue;
            }
            seen[start] = true;
            let mut stack = vec![start];
            let (mut n, mut sr, mut sc) = (0usize, 0.0, 0.0);
            while let Some(i) = stack.pop() {
                let (r, c) = (i / cols, i % cols);
                n += 1;
                sr += r as f64;
                sc += c as f64;
                let mut visit = |j: usize| {
                    if !seen[j] && unknown[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                };
                if r > 0 {
                    visit(i - cols);
                }
                if r + 1 < rows {
                    visit(i + cols);
                }
                if c > 0 {
                    visit(i - 1);
                }
                if c + 1 < cols {
                    visit(i + 1);
                }
            }
            if n >= min && best.is_none_or(|b| n > b.0) {
                best = Some((n, sr / n as f64, sc / n as f64));
            }
        }
        best
    }

    #[test]
    fn joined_runs_find_the_same_region_as_a_flood_fill_on_ragged_unknown_space() {
        // Near the percolation threshold: many components, U shapes whose arms join rows later, ties broken
        // by the region that starts first.
        for (seed, percent) in [(1u64, 55u64), (2, 62), (3, 45)] {
            let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
            let r = map.evaluation_region();
            let (rows, cols) = (r.row_end - r.row_begin, r.col_end - r.col_begin);
            let unknown: Vec<bool> = (0..rows * cols)
                .map(|i| {
                    let h = (i as u64 ^ seed.wrapping_mul(0x9E37_79B9_7F4A_7C15))
                        .wrapping_mul(0x2545_F491_4F6C_DD1D);
                    (h >> 33) % 100 < percent
                })
                .collect();
            observe_all_but(&mut map, |row, col| {
                unknown[(row - r.row_begin) * cols + col - r.col_begin]
            });
            let min = map.config().min_unknown_region_cells;
            let want = flood_fill_largest(&unknown, rows, cols, min);
            let got = map.largest_unknown_region();
            match (want, got) {
                (None, None) => {}
                (Some((n, row, col)), Some(region)) => {
                    assert_eq!(region.cell_count, n, "seed {seed}");
                    let [x, y] = map.grid().cell_centre(r.row_begin, r.col_begin);
                    let expected = [x + col as f32 * 0.002, y + row as f32 * 0.002];
                    assert!((region.centroid_m[0] - expected[0]).abs() < 1e-5);
                    assert!((region.centroid_m[1] - expected[1]).abs() < 1e-5);
                }
                other => panic!("seed {seed}: {other:?}"),
            }
        }
    }
}
