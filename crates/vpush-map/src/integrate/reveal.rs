//! Counting what a frame would reveal, for many frames against one map (the oracle's candidates, the view-gain
//! labels): [`RevealCounter`].
//!
//! Most pixels of a candidate's frame look at cells the map already knows, and a frame reveals only unknown
//! cells. So the counter keeps a summed-area table of the cells that count (unknown, inside the evaluation
//! region), made once per map state. A frame's count keeps the cells it has not touched yet (its open cells)
//! and drops a pixel before any work beyond its point unless its point's cell is open or its footprint's box
//! (bounded over every link case, eight pixels at a time) holds an open cell. Only the pixels kept get their
//! side of the interior's boundary, their links and their cover. Their touches would all be refused or
//! counted already, so the count is the same to the cell: a test holds it to integrating every pixel.

use std::cell::Cell;

use glam::{Affine3A, Vec3};

use super::footprint::{CellTouch, Footprints, LinkTest, PointsByCoordinate};
use super::lanes::{self, FootprintLanes};
use super::side::InteriorSide;
use super::{check_frame, FrameScratch, PixelBuffers};
use crate::{CellRect, DepthImage, MapError, OccupancyHeightMap, PinholeIntrinsics};

/// Rows `r0..=r1` and columns `c0..=c1` (which may lie outside the grid) clipped to a grid of `rows x cols`,
/// or None where nothing of them lies on it.
fn clip_box(
    (r0, r1, c0, c1): (i32, i32, i32, i32),
    rows: usize,
    cols: usize,
) -> Option<(usize, usize, usize, usize)> {
    let last = |n: usize| n as i32 - 1;
    let (r0, r1) = (r0.max(0), r1.min(last(rows)));
    let (c0, c1) = (c0.max(0), c1.min(last(cols)));
    (r0 <= r1 && c0 <= c1).then_some((r0 as usize, r1 as usize, c0 as usize, c1 as usize))
}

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

    /// The set, a bit per cell in row-major order.
    fn bits(&self) -> &[u64] {
        &self.bits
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
        let Some((r0, r1, c0, c1)) = clip_box((r0, r1, c0, c1), self.rows, self.cols) else {
            return false;
        };
        let n = Self::BLOCK;
        let (r0, r1) = (r0 / n, r1 / n + 1);
        let (c0, c1) = (c0 / n, c1 / n + 1);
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
            // A cell is revealed exactly when the frame touches it, so the count is how many revealable cells
            // the frame touches.
            if map.config.surface_fill {
                let pose = world_from_camera;
                let lanes = lanes::has_avx2();
                let count =
                    map.count_touched(scratch, (image, intrinsics, pose), revealable, lanes);
                return Ok(count as i64);
            }
            let wanted = |index: u32| revealable.contains(index);
            map.touch_frame(scratch, image, intrinsics, world_from_camera, wanted);
            let revealed = scratch.cells.touched_count() as i64;
            scratch.cells.drain(|_, _, _| ());
            return Ok(revealed);
        }
        map.touch_frame(scratch, image, intrinsics, world_from_camera, |_| true);
        let board = map.config.board_top_z_m;
        let mut revealed = 0i64;
        scratch.cells.drain(|i, top_z, _| {
            if !region.contains(i / cols, i % cols) {
                return;
            }
            let after = map.counts_as_unknown_of(
                map.observations[i].saturating_add(1),
                map.observed_log_odds(i, top_z - board),
            );
            revealed += i64::from(map.counts_as_unknown(i)) - i64::from(after);
        });
        Ok(revealed)
    }
}

/// A counted frame's working memory, kept with its [`FrameScratch`].
#[derive(Debug, Default)]
pub(super) struct CountScratch {
    /// The revealable cells not yet touched by the frame, a bit per cell: a touch clears its cell's bit, so
    /// no cell is counted twice and a pixel whose cells are all counted already is dropped.
    open: Vec<u64>,
    /// The pixels of the row being counted that may touch an open cell: their column, and whether their
    /// reach was decided (see `Footprints::cover`).
    row_pixels: Vec<(u32, bool)>,
    /// Whether a pixel's side is decided this frame (each pixel is a neighbour of up to four).
    made: Vec<bool>,
}

/// The open cells of a count as bits that a pixel's test and its touches share.
struct OpenCells<'a> {
    bits: &'a [Cell<u64>],
    rows: usize,
    cols: usize,
}

impl OpenCells<'_> {
    #[inline(always)]
    fn contains(&self, index: u32) -> bool {
        let i = index as usize;
        self.bits
            .get(i / 64)
            .is_some_and(|w| (w.get() >> (i % 64)) & 1 == 1)
    }

    /// Clears cell `index`; whether it was open.
    #[inline(always)]
    fn close(&self, index: u32) -> bool {
        let i = index as usize;
        let Some(word) = self.bits.get(i / 64) else {
            return false;
        };
        let bit = 1u64 << (i % 64);
        let was = word.get();
        word.set(was & !bit);
        was & bit != 0
    }

    /// Whether an open cell lies in rows `r0..=r1` and columns `c0..=c1` (clipped to the grid): a row's cells
    /// are consecutive bits, so a row costs a word or two.
    fn any_in(&self, r0: i32, r1: i32, c0: i32, c1: i32) -> bool {
        let Some((r0, r1, c0, c1)) = clip_box((r0, r1, c0, c1), self.rows, self.cols) else {
            return false;
        };
        (r0..=r1).any(|r| {
            let first = r * self.cols + c0;
            self.any_bit_in(first, first + (c1 - c0) + 1)
        })
    }

    /// Whether a bit of `first..end` is set.
    fn any_bit_in(&self, first: usize, end: usize) -> bool {
        let (w0, w1) = (first / 64, (end - 1) / 64);
        (w0..=w1).any(|w| {
            let Some(word) = self.bits.get(w) else {
                return false;
            };
            let lo = if w == w0 { first % 64 } else { 0 };
            let hi = if w == w1 { (end - 1) % 64 } else { 63 };
            let mask = (u64::MAX >> (63 - hi)) & (u64::MAX << lo);
            word.get() & mask != 0
        })
    }
}

impl OccupancyHeightMap {
    /// How many cells of `revealable` the frame touches: what [`Self::touch_frame`] with `revealable` as its
    /// wanted cells would touch, with no per-pixel work beyond the points for the pixels that cannot touch an
    /// open cell (the lanes' boxes, then the open cells themselves), and none at all for the cells once
    /// counted. The count does not depend on the order in which the pixels touch their cells, so the rows go
    /// in order and each row's pixels in two passes: first those that may touch an open cell are found and
    /// their sides (and their neighbours', which their footprints read) are decided, then they are covered.
    /// `lanes`: whether the CPU runs them (`has_avx2`); without, every pixel with a point is covered.
    pub(super) fn count_touched(
        &self,
        scratch: &mut FrameScratch,
        (image, intrinsics, pose): (&DepthImage, &PinholeIntrinsics, &Affine3A),
        revealable: &CellSums,
        lanes: bool,
    ) -> usize {
        self.world_points_as(&mut scratch.pixels, image, intrinsics, pose, false);
        let (w, h) = (image.width() as usize, image.height() as usize);
        let FrameScratch { pixels, count, .. } = scratch;
        let CountScratch {
            open,
            row_pixels,
            made,
        } = count;
        made.clear();
        made.resize(w * h, false);
        open.clear();
        open.extend_from_slice(revealable.bits());
        let open = OpenCells {
            bits: Cell::from_mut(&mut open[..]).as_slice_of_cells(),
            rows: self.grid.rows,
            cols: self.grid.cols,
        };
        let PixelBuffers {
            xs, ys, zs, inside, ..
        } = pixels;
        inside.resize(w * h, false);
        let points = PointsByCoordinate {
            x: xs,
            y: ys,
            z: zs,
        };
        let side = InteriorSide::new(&self.grid, self.evaluation_region());
        let camera_origin: Vec3 = pose.translation.into();
        let mut touched = 0;
        let (half_u, half_v) = super::half_pixel_steps(intrinsics, pose);
        let coordinates = [&xs[..], &ys[..], &zs[..], image.depth_m()];
        let frame_lanes = self.lanes_of(coordinates, w, (half_u, half_v), None);
        let lanes = lanes.then_some(&frame_lanes);
        let test = self.surface_test(pose);
        for v in 0..h {
            row_pixels.clear();
            open_pixels_of_row(v, (w, h), xs, lanes, revealable, &open, row_pixels);
            for_each_neighbourhood(row_pixels, v, (w, h), |j| {
                if !made[j] {
                    inside[j] = side.of_point(points.at(j), camera_origin);
                    made[j] = true;
                }
            });
            let footprints = Footprints {
                grid: self.grid,
                region: self.evaluation,
                inside,
                points,
                depth: image.depth_m(),
                links: LinkTest {
                    test,
                    points,
                    inside,
                    width: w,
                    height: h,
                },
                labels: None,
                width: w,
                height: h,
                half_u,
                half_v,
                reach: Some(revealable),
                lanes: None,
            };
            let wanted = |index: u32| open.contains(index);
            let mut sink = |t: CellTouch| touched += usize::from(open.close(t.index));
            for &(u, reached) in row_pixels.iter() {
                let i = v * w + u as usize;
                let p = points.at(i);
                if !inside[i] {
                    // Every revealable cell lies in the interior, which a pixel outside it never touches.
                    continue;
                }
                // Its point's cell: an open cell lies in the interior, as the pixel does.
                if let Some((row, col)) = self.grid.cell_of(p.x, p.y) {
                    let index = self.grid.index(row, col) as u32;
                    if wanted(index) {
                        sink(CellTouch {
                            index,
                            z: p.z,
                            label: crate::LABEL_NONE,
                        });
                    }
                }
                footprints.cover(u as usize, v, reached, &wanted, &mut sink);
            }
        }
        touched
    }
}

/// Calls `f` with each pixel of row `v` in `row_pixels` and its four neighbours, those the footprint pass
/// reads (a pixel may come more than once).
fn for_each_neighbourhood(
    row_pixels: &[(u32, bool)],
    v: usize,
    (w, h): (usize, usize),
    mut f: impl FnMut(usize),
) {
    for &(u, _) in row_pixels {
        let (u, i) = (u as usize, v * w + u as usize);
        f(i);
        if u > 0 {
            f(i - 1);
        }
        if u + 1 < w {
            f(i + 1);
        }
        if v > 0 {
            f(i - w);
        }
        if v + 1 < h {
            f(i + w);
        }
    }
}

/// The pixels of row `v` that may touch an open cell, into `out`: by the lanes' boxes, the blocks' table and
/// then the open cells, where the lanes run (rows and columns with neighbours on all sides); elsewhere every
/// pixel with a point (`xs` not NaN), its reach left to the footprint pass.
fn open_pixels_of_row(
    v: usize,
    (w, h): (usize, usize),
    xs: &[f32],
    lanes: Option<&FootprintLanes<'_>>,
    revealable: &CellSums,
    open: &OpenCells<'_>,
    out: &mut Vec<(u32, bool)>,
) {
    let n = FootprintLanes::LANES;
    let mut unsure = |u: usize| {
        if !xs[v * w + u].is_nan() {
            out.push((u as u32, false));
        }
    };
    let Some(lanes) = lanes.filter(|_| v > 0 && v + 1 < h && w > n + 1) else {
        (0..w).for_each(unsure);
        return;
    };
    unsure(0);
    unsure(w - 1);
    // Groups of eight from column 1; the last group ends at column w - 2 and may overlap the one before it
    // (its pixels already done are masked off).
    let mut u = 1;
    while u < w - 1 {
        let start = u.min(w - 1 - n);
        let done = (1u32 << (u - start)) - 1;
        let boxes = lanes.count_boxes(v * w + start);
        let mut sure = boxes.sure & !done;
        while sure != 0 {
            let k = sure.trailing_zeros() as usize;
            sure &= sure - 1;
            let (r0, r1, c0, c1) = (boxes.r0[k], boxes.r1[k], boxes.c0[k], boxes.c1[k]);
            let cell = boxes.cell[k];
            let point_may = cell >= 0 && open.contains(cell as u32);
            if point_may || (revealable.any_in(r0, r1, c0, c1) && open.any_in(r0, r1, c0, c1)) {
                out.push(((start + k) as u32, true));
            }
        }
        let mut left = boxes.unsure & !done;
        while left != 0 {
            let k = left.trailing_zeros() as usize;
            left &= left - 1;
            out.push(((start + k) as u32, false));
        }
        u = start + n;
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
