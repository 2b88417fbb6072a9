//! Counting what a frame would reveal, for many frames against one map (the oracle's candidates, the view-gain
//! labels): [`RevealCounter`].
//!
//! Most pixels of a candidate's frame look at cells the map already knows, and a frame reveals only unknown
//! cells. So the counter keeps a summed-area table of the cells that count (unknown, inside the evaluation
//! region), made once per map state, and a pixel whose footprint cannot reach one of them is dropped before it
//! is linked to its neighbours or covered: its touches would all be refused anyway, so the count is the same
//! to the cell (a test holds it to the count with every pixel covered).

use glam::Affine3A;

use super::{check_frame, FrameScratch};
use crate::{CellRect, DepthImage, MapError, OccupancyHeightMap, PinholeIntrinsics};

/// A set of cells as a bit per cell (what a touch asks: 19 kB for the default grid, where the map's layers
/// are 300 kB and more), and a summed-area table of the blocks of [`Self::BLOCK`] x [`Self::BLOCK`] cells that
/// hold one (what a pixel asks: any member in a box, in four reads of a 38 kB table). Both stay in the core's
/// cache while a frame's pixel buffers stream past.
#[derive(Debug)]
pub(super) struct CellSums {
    bits: Vec<u64>,
    /// `(block_rows + 1) x (block_cols + 1)`: entry `(r, c)` counts the member blocks in block rows `< r` and
    /// block columns `< c`.
    block_sums: Vec<u32>,
    rows: usize,
    cols: usize,
    block_cols: usize,
}

impl CellSums {
    /// Cells per block side: a box is widened to whole blocks, so a larger block drops fewer pixels; a smaller
    /// one makes a larger table.
    const BLOCK: usize = 4;

    /// The set of the cells `member` accepts, over a grid of `rows x cols`.
    pub(super) fn of(rows: usize, cols: usize, member: impl Fn(usize) -> bool) -> Self {
        let n = Self::BLOCK;
        let (block_rows, block_cols) = (rows.div_ceil(n), cols.div_ceil(n));
        let mut bits = vec![0u64; (rows * cols).div_ceil(64)];
        let mut blocks = vec![false; block_rows * block_cols];
        for row in 0..rows {
            for col in 0..cols {
                let i = row * cols + col;
                if member(i) {
                    bits[i / 64] |= 1 << (i % 64);
                    blocks[(row / n) * block_cols + col / n] = true;
                }
            }
        }
        let stride = block_cols + 1;
        let mut block_sums = vec![0u32; (block_rows + 1) * stride];
        for row in 0..block_rows {
            let mut in_row = 0u32;
            for col in 0..block_cols {
                in_row += u32::from(blocks[row * block_cols + col]);
                block_sums[(row + 1) * stride + col + 1] =
                    block_sums[row * stride + col + 1] + in_row;
            }
        }
        Self {
            bits,
            block_sums,
            rows,
            cols,
            block_cols,
        }
    }

    /// Whether cell `index` is in the set.
    #[inline(always)]
    pub(super) fn contains(&self, index: u32) -> bool {
        let i = index as usize;
        self.bits
            .get(i / 64)
            .is_some_and(|w| (w >> (i % 64)) & 1 == 1)
    }

    /// Whether a cell of the set may lie in rows `r0..=r1` and columns `c0..=c1` (grid coordinates that may lie
    /// outside the grid; they are clipped to it): false only where none does, true where a block that the box
    /// overlaps holds one.
    #[inline]
    pub(super) fn any_in(&self, r0: i32, r1: i32, c0: i32, c1: i32) -> bool {
        let last = |n: usize| n as i32 - 1;
        let (r0, r1) = (r0.max(0), r1.min(last(self.rows)));
        let (c0, c1) = (c0.max(0), c1.min(last(self.cols)));
        if r0 > r1 || c0 > c1 {
            return false;
        }
        let n = Self::BLOCK;
        let (r0, r1) = (r0 as usize / n, r1 as usize / n + 1);
        let (c0, c1) = (c0 as usize / n, c1 as usize / n + 1);
        let stride = self.block_cols + 1;
        let at = |r: usize, c: usize| self.block_sums[r * stride + c];
        at(r1, c1) + at(r0, c0) > at(r0, c1) + at(r1, c0)
    }
}

/// Counts the unknown cells that frames would reveal against one map, without changing it: what
/// [`OccupancyHeightMap::unknown_revealed_by`] counts, made once for many frames (each call of that method
/// makes its own). Made by [`OccupancyHeightMap::reveal_counter`]; share one across threads, each with its own
/// [`FrameScratch`].
#[derive(Debug)]
pub struct RevealCounter<'a> {
    map: &'a OccupancyHeightMap,
    /// The cells a frame can reveal, where only never-observed cells count as unknown (then a cell is revealed
    /// exactly when a frame touches it). `None` where uncertain cells count too: any cell a frame touches may
    /// change its state, so every pixel is covered.
    revealable: Option<CellSums>,
}

impl OccupancyHeightMap {
    /// A counter of what frames would reveal against this map as it is now (see [`RevealCounter`]).
    pub fn reveal_counter(&self) -> RevealCounter<'_> {
        let revealable = (!self.config.unknown_counts_uncertain).then(|| {
            let region = self.evaluation;
            let cols = self.grid.cols;
            CellSums::of(self.grid.rows, cols, |i| {
                self.counts_as_unknown(i) && region.contains(i / cols, i % cols)
            })
        });
        RevealCounter {
            map: self,
            revealable,
        }
    }

    /// How many more cells of the evaluation region would count as known after integrating this frame, without
    /// changing the map: exactly `unknown_cell_count()` before minus after [`Self::integrate`] on a copy, but
    /// touching only the cells under the frame (no copy of the map). What a clairvoyant planner or a view-gain
    /// label counts per candidate; `scratch` is per thread. Negative only where uncertain cells count as
    /// unknown and the frame makes known cells uncertain. For many frames against one map,
    /// [`Self::reveal_counter`] makes its table once.
    pub fn unknown_revealed_by(
        &self,
        scratch: &mut FrameScratch,
        image: &DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
    ) -> Result<i64, MapError> {
        self.reveal_counter()
            .unknown_revealed_by(scratch, image, intrinsics, world_from_camera)
    }
}

impl RevealCounter<'_> {
    /// [`OccupancyHeightMap::unknown_revealed_by`] against the counter's map.
    pub fn unknown_revealed_by(
        &self,
        scratch: &mut FrameScratch,
        image: &DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
    ) -> Result<i64, MapError> {
        let map = self.map;
        check_frame(image, intrinsics, world_from_camera)?;
        scratch.fit(map);
        let region: CellRect = map.evaluation;
        let cols = map.grid.cols;
        if let Some(revealable) = &self.revealable {
            // A cell is revealed exactly when the frame touches it: the frame's cells are filtered before any
            // per-cell work (most are known), its pixels before any per-pixel work beyond their points, and the
            // count is how many cells it touched.
            let wanted = |index: u32| revealable.contains(index);
            map.touch_frame(
                scratch,
                image,
                intrinsics,
                world_from_camera,
                wanted,
                Some(revealable),
            );
            let cells = &mut scratch.cells;
            for &index in &cells.touched {
                cells.top_z[index as usize] = f32::NEG_INFINITY;
            }
            let revealed = cells.touched.len() as i64;
            cells.touched.clear();
            return Ok(revealed);
        }
        map.touch_frame(
            scratch,
            image,
            intrinsics,
            world_from_camera,
            |_| true,
            None,
        );
        let board = map.config.board_top_z_m;
        let mut revealed = 0i64;
        let cells = &mut scratch.cells;
        for &index in &cells.touched {
            let i = index as usize;
            let top_height = cells.top_z[i] - board;
            cells.top_z[i] = f32::NEG_INFINITY;
            if !region.contains(i / cols, i % cols) {
                continue;
            }
            let after = map.counts_as_unknown_of(
                map.observations[i].saturating_add(1),
                map.observed_log_odds(i, top_height),
            );
            revealed += i64::from(map.counts_as_unknown(i)) - i64::from(after);
        }
        cells.touched.clear();
        Ok(revealed)
    }
}

#[cfg(test)]
mod tests {
    use super::CellSums;

    #[test]
    fn a_box_holds_a_member_whenever_one_lies_in_it_and_its_blocks_bound_it() {
        let (rows, cols) = (13, 23);
        let member = |i: usize| (i * 7919).is_multiple_of(29);
        let sums = CellSums::of(rows, cols, member);
        for i in 0..rows * cols + 70 {
            assert_eq!(
                sums.contains(i as u32),
                i < rows * cols && member(i),
                "cell {i}"
            );
        }
        let n = CellSums::BLOCK as i32;
        let any = |r0: i32, r1: i32, c0: i32, c1: i32| {
            (r0.max(0)..=r1.min(rows as i32 - 1)).any(|r| {
                (c0.max(0)..=c1.min(cols as i32 - 1))
                    .any(|c| member(r as usize * cols + c as usize))
            })
        };
        let (mut exact, mut widened) = (0, 0);
        for r0 in -2..15 {
            for r1 in r0 - 1..15 {
                for c0 in -2..25 {
                    for c1 in c0 - 1..25 {
                        let said = sums.any_in(r0, r1, c0, c1);
                        // Never a miss; a yes only where the box's blocks hold a member.
                        assert!(!any(r0, r1, c0, c1) || said, "{r0}..={r1} x {c0}..={c1}");
                        let blocks = |a: i32, b: i32, n_max: usize| {
                            let (a, b) = (a.max(0), b.min(n_max as i32 - 1));
                            (a <= b).then(|| (a / n * n, (b / n + 1) * n - 1))
                        };
                        let expected = match (blocks(r0, r1, rows), blocks(c0, c1, cols)) {
                            (Some((br0, br1)), Some((bc0, bc1))) => any(br0, br1, bc0, bc1),
                            _ => false,
                        };
                        assert_eq!(said, expected, "{r0}..={r1} x {c0}..={c1}");
                        if said == any(r0, r1, c0, c1) {
                            exact += 1;
                        } else {
                            widened += 1;
                        }
                    }
                }
            }
        }
        assert!(exact > 0 && widened > 0, "{exact} exact, {widened} widened");
    }
}
