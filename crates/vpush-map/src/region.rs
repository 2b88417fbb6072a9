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
        let (rows, cols) = (rect.row_end - rect.row_begin, rect.col_end - rect.col_begin);
        let local = |r: usize, c: usize| r * cols + c;
        let mut seen = vec![false; rows * cols];
        let mut stack = Vec::new();
        let mut best: Option<UnknownRegion> = None;
        for r0 in 0..rows {
            for c0 in 0..cols {
                if seen[local(r0, c0)] || !self.is_unknown_local(r0, c0) {
                    continue;
                }
                seen[local(r0, c0)] = true;
                stack.push((r0, c0));
                let (mut count, mut sum_r, mut sum_c) = (0usize, 0f64, 0f64);
                while let Some((r, c)) = stack.pop() {
                    count += 1;
                    sum_r += r as f64;
                    sum_c += c as f64;
                    let neighbours = [
                        (r.wrapping_sub(1), c),
                        (r + 1, c),
                        (r, c.wrapping_sub(1)),
                        (r, c + 1),
                    ];
                    for (nr, nc) in neighbours {
                        if nr < rows
                            && nc < cols
                            && !seen[local(nr, nc)]
                            && self.is_unknown_local(nr, nc)
                        {
                            seen[local(nr, nc)] = true;
                            stack.push((nr, nc));
                        }
                    }
                }
                if count >= self.config.min_unknown_region_cells
                    && best.is_none_or(|b| count > b.cell_count)
                {
                    let g = &self.grid;
                    let mean_row = rect.row_begin as f64 + sum_r / count as f64;
                    let mean_col = rect.col_begin as f64 + sum_c / count as f64;
                    let x = f64::from(g.x_min_m) + (mean_col + 0.5) * f64::from(g.cell_size_m);
                    let y = f64::from(g.y_min_m) + (mean_row + 0.5) * f64::from(g.cell_size_m);
                    best = Some(UnknownRegion {
                        cell_count: count,
                        centroid_m: [x as f32, y as f32],
                    });
                }
            }
        }
        best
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

    #[inline]
    fn is_unknown_local(&self, r: usize, c: usize) -> bool {
        let rect = self.evaluation;
        self.counts_as_unknown(self.grid.index(rect.row_begin + r, rect.col_begin + c))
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
}
