//! The planners' ray walk, eight rays at a time in AVX2 lanes.
//!
//! A planning step walks millions of cells (GMC: 128 candidates of 432 rays, some 108 cells each), and a cell
//! of the one-ray walk costs about 13 cycles on the development machine: its branches (a column or a row step,
//! what the cell holds) follow the map, and no predictor learns them. Here each of eight lanes walks a ray,
//! the branches become selects, and a lane whose ray ends takes the next ray, so the lanes stay full. Every
//! lane does the one-ray walk's arithmetic in its order (no fused multiply-adds, the same comparisons), so each
//! ray gathers what [`super::RayWalk::outcomes_one_ray_at_a_time`] gathers, bit for bit; a test holds the two
//! together on every ray of sampled candidates.
//!
//! What made it pay, measured on GMC's step (docs/performance.md):
//! - one load per lane and step ([`LaneTable`]: a float per cell that says both whether it is unknown and how
//!   high a column stands in it), gathered;
//! - a lane's next cell computed without waiting for what its current cell holds, so that the loads of the
//!   next steps start while this one's are on their way;
//! - a new ray put into its lane by broadcasts and blends, not through memory;
//! - the rays' starts (`OccupancyHeightMap::table_walk`: a normalisation, the clip to the region and the band,
//!   the first cell and its boundaries, some ten divisions) eight at a time too, by the same operations in
//!   their order; one at a time they were a tenth of the ranker's step.
//!
//! SSE2 lanes (the baseline x86-64, through a portable vector crate) were tried first: without a blend
//! instruction every select took three, and the walk was no faster than one ray at a time.
//!
//! With `vpush-learn`'s SIMD dispatch and dense products, `vpush-map`'s pixel lanes and `vpush-sim`'s span lanes,
//! one of the five modules of vpush with `unsafe` code: a function compiled for
//! AVX2 may be called only once the CPU is known to have it, and a gather reads through a pointer (its
//! indices are clamped into the table). Without AVX2, or off x86-64, the rays walk one at a time.
#![allow(unsafe_code)]

use vpush_core::cpu::has_avx2;
use vpush_map::{ColumnTable, OccupancyHeightMap};

use super::{RayOutcome, RayWalk};

/// What the lanes read of each cell of a [`ColumnTable`]'s region, as one float: NaN for unknown space, the
/// column's top (metres above the board) where a known column stands, minus infinity where the cell is known
/// empty. So one load per lane and step tells both whether the cell is unknown and whether the ray's height is
/// at or below a column's top (the comparisons are false for NaN and for minus infinity). Never empty.
pub(super) struct LaneTable {
    cells: Vec<f32>,
}

impl LaneTable {
    /// The lanes' table of `columns`, or None where the CPU lacks AVX2 (the rays then walk one at a time).
    pub(super) fn new(map: &OccupancyHeightMap, columns: &ColumnTable) -> Option<Self> {
        if !has_avx2() || columns.kinds().is_empty() {
            return None;
        }
        let region = columns.region();
        let width = region.col_end - region.col_begin;
        let heights = map.height_m();
        let mut cells = Vec::with_capacity(columns.kinds().len());
        for (row, kinds) in (region.row_begin..).zip(columns.kinds().chunks_exact(width)) {
            let cols = region.col_begin..region.col_end;
            cells.extend(cols.zip(kinds).map(|(col, &kind)| {
                match kind {
                    ColumnTable::UNKNOWN => f32::NAN,
                    // A column whose top is not a number never stops the one-ray walk either.
                    ColumnTable::COLUMN => heights
                        .get(map.grid().index(row, col))
                        .copied()
                        .filter(|top| !top.is_nan())
                        .unwrap_or(f32::NEG_INFINITY),
                    _ => f32::NEG_INFINITY,
                }
            }));
        }
        Some(Self { cells })
    }
}

/// Each ray's outcome, walked eight at a time.
pub(super) fn walk_rays<const N: usize>(
    walk: &RayWalk<'_, N>,
    table: &LaneTable,
) -> Vec<RayOutcome<N>> {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: a lane table exists only where the CPU has AVX2, the only feature the walk is compiled for.
        unsafe { avx2::walk_rays(walk, &table.cells) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = table;
        walk.outcomes_one_ray_at_a_time()
    }
}

/// Each ray's start in lanes ([`avx2::starts`]), or None where the CPU lacks AVX2: what the tests hold to
/// `OccupancyHeightMap::table_walk`.
#[cfg(test)]
pub(super) fn starts_in_lanes<const N: usize>(
    walk: &RayWalk<'_, N>,
) -> Option<Vec<(usize, vpush_map::TableWalk, f32)>> {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: called only where the CPU has AVX2, the only feature the starts are compiled for.
        has_avx2().then(|| unsafe { avx2::starts(walk) })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = walk;
        None
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use bytemuck::cast;
    use vpush_map::{RayEnd, TableWalk};

    use super::super::{horizontal_share, RayOutcome, RayState, RayWalk};

    const LANES: usize = 8;

    /// A lane's value of a vector.
    #[inline(always)]
    fn lane_f(v: __m256, lane: usize) -> f32 {
        cast::<__m256, [f32; LANES]>(v)[lane]
    }
    #[inline(always)]
    fn lane_i(v: __m256i, lane: usize) -> i32 {
        cast::<__m256i, [i32; LANES]>(v)[lane]
    }

    /// `v` with `value` in the lanes of `mask`: a broadcast and a blend, where writing one lane through
    /// memory would make the vector's next load wait for the store.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn put_f(v: &mut __m256, mask: __m256i, value: f32) {
        *v = _mm256_blendv_ps(*v, _mm256_set1_ps(value), _mm256_castsi256_ps(mask));
    }
    #[target_feature(enable = "avx2")]
    #[inline]
    fn put_i(v: &mut __m256i, mask: __m256i, value: i32) {
        *v = _mm256_blendv_epi8(*v, _mm256_set1_epi32(value), mask);
    }

    /// The mask of lane `lane` alone.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn lane_mask(lane: usize) -> __m256i {
        let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        _mm256_cmpeq_epi32(lanes, _mm256_set1_epi32(lane as i32))
    }

    /// The walk of every lane, a vector per field (lanes outside `active` hold no ray; their arithmetic goes
    /// on and is masked away), as [`vpush_map::OccupancyHeightMap::march_ray_through`] walks one ray.
    struct Lanes {
        active: __m256i,
        ray: [usize; LANES],
        t1: __m256,
        t_enter: __m256,
        t_next_col: __m256,
        t_next_row: __m256,
        dt_col: __m256,
        dt_row: __m256,
        /// The ray's height is `z_at_zero + z_per_m t` at `t` metres along it: the origin's height and the
        /// direction's z where it descends, its starting height and 0 where it does not (0 t adds nothing: t
        /// is finite, so the sum is the starting height bit for bit).
        z_at_zero: __m256,
        z_per_m: __m256,
        /// The origin's height and the direction's z, for where the ray meets the board.
        origin_z: [f32; LANES],
        dz: [f32; LANES],
        /// The ray's cell in the table; its grid index is needed only where it ends.
        local: __m256i,
        step_col: __m256i,
        local_row_step: __m256i,
        cols_left: __m256i,
        rows_left: __m256i,
        in_unknown: __m256i,
    }

    /// What the rays of the lanes gathered ([`RayState`] and the other rates' visibility and revealed
    /// area), a vector per field.
    struct Gathered<const N: usize> {
        horizontal: __m256,
        vis: __m256,
        revealed: __m256,
        run_ig: __m256,
        rse_vis: __m256,
        in_run: __m256,
        other_vis: [__m256; N],
        other_revealed: [__m256; N],
    }

    /// One step of every lane: its cell and where it entered and left it, and how its ray ended.
    struct Step {
        local: __m256i,
        t_enter: __m256,
        t_exit: __m256,
        on_board: __m256i,
        on_column: __m256i,
        ended: __m256i,
    }

    /// Walks every ray of `walk` through `cells` (the lane table of its columns), eight at a time.
    #[target_feature(enable = "avx2")]
    pub(super) fn walk_rays<const N: usize>(
        walk: &RayWalk<'_, N>,
        cells: &[f32],
    ) -> Vec<RayOutcome<N>> {
        let rays = walk.rays;
        // A ray that misses the region and the band keeps the outcome of a ray not walked, as the one-ray
        // walk ends it.
        let mut outcomes = vec![RayOutcome::unwalked(); rays.directions.len()];
        if cells.is_empty() {
            return walk.outcomes_one_ray_at_a_time();
        }
        // Each ray's start first, apart from the walk's lanes.
        let starts = starts(walk);
        let mut starts = starts.iter();
        let board_m = walk.map.config().board_top_z_m;
        let table = LaneCells {
            cells,
            last: _mm256_set1_epi32((cells.len() - 1).min(i32::MAX as usize) as i32),
            board_m: _mm256_set1_ps(board_m),
        };
        let (mut lanes, mut gathered) = (Lanes::idle(), Gathered::<N>::idle());
        for lane in 0..LANES {
            if let Some(start) = starts.next() {
                lanes.load(lane, start, &mut gathered);
            }
        }
        while _mm256_testz_si256(lanes.active, lanes.active) == 0 {
            let s = lanes.step(walk, &table, &mut gathered);
            if _mm256_testz_si256(s.ended, s.ended) != 0 {
                continue;
            }
            let mut ended = _mm256_movemask_ps(_mm256_castsi256_ps(s.ended)) as u32;
            while ended != 0 {
                let lane = ended.trailing_zeros() as usize;
                ended &= ended - 1;
                let (end, end_distance_m) = lanes.end_of(lane, &s, board_m, walk);
                outcomes[lanes.ray[lane]] = gathered.outcome(lane, end, end_distance_m);
                match starts.next() {
                    Some(start) => lanes.load(lane, start, &mut gathered),
                    None => put_i(&mut lanes.active, lane_mask(lane), 0),
                }
            }
        }
        outcomes
    }

    /// Every ray's start as `OccupancyHeightMap::table_walk` finds it, with the horizontal share of its
    /// direction, for the rays that have one (not degenerate, and meeting the region and the band), in the
    /// rays' order. Eight rays at a time: each lane does `table_walk`'s operations in their order, its
    /// branches as selects ([`f32_max`]). The rays' divisions one at a time were a tenth of the ranker's step.
    #[target_feature(enable = "avx2")]
    pub(super) fn starts<const N: usize>(walk: &RayWalk<'_, N>) -> Vec<(usize, TableWalk, f32)> {
        let rays = walk.rays;
        let g = *walk.map.grid();
        let rect = walk.columns.region();
        let (origin, max_range_m) = (rays.origin, rays.max_range_m);
        let directions = &rays.directions;
        let mut out = Vec::with_capacity(directions.len());
        let one_at_a_time = |out: &mut Vec<_>, first: usize| {
            for (ray, &d) in directions.iter().enumerate().skip(first) {
                let start =
                    walk.map
                        .table_walk(walk.columns, walk.ceiling_m, origin, d, max_range_m);
                if let Some(start) = start {
                    out.push((ray, start, horizontal_share(d)));
                }
            }
        };
        let (rows, cols) = (rect.row_end.min(g.rows), rect.col_end.min(g.cols));
        let degenerate_view = !(origin.is_finite() && max_range_m > 0.0)
            || rect.row_begin >= rows
            || rect.col_begin >= cols;
        // The lanes hold indices in 32 bits.
        if degenerate_view || g.rows * g.cols > i32::MAX as usize {
            one_at_a_time(&mut out, 0);
            return out;
        }
        let view = ViewStart::new(walk, (rows, cols));
        let mut ray = 0;
        while ray + LANES <= directions.len() {
            let group = &directions[ray..ray + LANES];
            let lanes = view.group(group);
            let mut valid = lanes.valid;
            while valid != 0 {
                let k = valid.trailing_zeros() as usize;
                valid &= valid - 1;
                out.push((ray + k, lanes.walk(k, &view), horizontal_share(group[k])));
            }
            ray += LANES;
        }
        one_at_a_time(&mut out, ray);
        out
    }

    /// What every ray of a view shares in `table_walk`: the origin, the rectangle's edges in cells and metres,
    /// the band, the grid.
    struct ViewStart {
        origin: glam::Vec3,
        max_range_m: f32,
        board_m: f32,
        ceiling_m: f32,
        /// `origin.z > board + ceiling`: a ray that does not descend then misses the band.
        above_band: bool,
        /// Rows `row_lo..row_hi`, columns `col_lo..col_hi`.
        row_lo: i32,
        row_hi: i32,
        col_lo: i32,
        col_hi: i32,
        x_m: [f32; 2],
        y_m: [f32; 2],
        /// Whether the origin lies inside the rectangle's x and y slabs (what a ray parallel to one needs).
        in_x: bool,
        in_y: bool,
        grid: vpush_map::GridGeometry,
    }

    /// `f32::max(p, q)` lane by lane, for a `p` that is never NaN: `max_ps(q, p)` keeps `p` on a tie (`0.0`
    /// and `-0.0`) and where `q` is NaN, as `f32::max` does here (a test holds the starts to it, bit for bit).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn f32_max(p: __m256, q: __m256) -> __m256 {
        _mm256_max_ps(q, p)
    }

    /// `f32::min(p, q)` lane by lane, for a `p` that is never NaN (as [`f32_max`]).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn f32_min(p: __m256, q: __m256) -> __m256 {
        _mm256_min_ps(q, p)
    }

    /// `|v|` lane by lane.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn abs(v: __m256) -> __m256 {
        _mm256_andnot_ps(_mm256_set1_ps(-0.0), v)
    }

    /// Eight rays' unit directions, where they are parallel to the x and the y axis, and their parts inside the
    /// rectangle and the band (`t0..t1`), with the lanes that have one (`ok`).
    struct Clipped {
        ok: __m256,
        unit: [__m256; 3],
        tiny: [__m256; 2],
        t0: __m256,
        t1: __m256,
    }

    /// Eight rays' starts, a vector per field, and a bit per ray that has one.
    struct StartLanes {
        valid: u32,
        t0: [f32; LANES],
        t1: [f32; LANES],
        row: [i32; LANES],
        col: [i32; LANES],
        step_col: [i32; LANES],
        step_row: [i32; LANES],
        t_next_col: [f32; LANES],
        t_next_row: [f32; LANES],
        dt_col: [f32; LANES],
        dt_row: [f32; LANES],
        dz: [f32; LANES],
        z_level: [f32; LANES],
    }

    impl ViewStart {
        fn new<const N: usize>(walk: &RayWalk<'_, N>, (rows, cols): (usize, usize)) -> Self {
            let g = *walk.map.grid();
            let rect = walk.columns.region();
            let (row_lo, row_hi) = (rect.row_begin as i64, rows as i64);
            let (col_lo, col_hi) = (rect.col_begin as i64, cols as i64);
            // As `clip_ray` computes them.
            let x_m = [
                g.x_min_m + col_lo as f32 * g.cell_size_m,
                g.x_min_m + col_hi as f32 * g.cell_size_m,
            ];
            let y_m = [
                g.y_min_m + row_lo as f32 * g.cell_size_m,
                g.y_min_m + row_hi as f32 * g.cell_size_m,
            ];
            let origin = walk.rays.origin;
            let board_m = walk.map.config().board_top_z_m;
            Self {
                origin,
                max_range_m: walk.rays.max_range_m,
                board_m,
                ceiling_m: walk.ceiling_m,
                above_band: origin.z > board_m + walk.ceiling_m,
                row_lo: row_lo as i32,
                row_hi: row_hi as i32,
                col_lo: col_lo as i32,
                col_hi: col_hi as i32,
                x_m,
                y_m,
                in_x: !(origin.x < x_m[0] || origin.x >= x_m[1]),
                in_y: !(origin.y < y_m[0] || origin.y >= y_m[1]),
                grid: g,
            }
        }

        /// `begin_walk`'s unit directions and `clip_ray`'s part of each ray, eight rays at a time.
        #[target_feature(enable = "avx2")]
        fn clip(&self, directions: &[glam::Vec3]) -> Clipped {
            let set = _mm256_set1_ps;
            let lanes = |f: fn(&glam::Vec3) -> f32| {
                let values: [f32; LANES] = std::array::from_fn(|k| f(&directions[k]));
                cast::<[f32; LANES], __m256>(values)
            };
            let (dx, dy, dz) = (lanes(|d| d.x), lanes(|d| d.y), lanes(|d| d.z));
            let mul = _mm256_mul_ps;
            // `Vec3::length`: the square root of (x x + y y) + z z; valid where positive and finite.
            let length = _mm256_sqrt_ps(_mm256_add_ps(
                _mm256_add_ps(mul(dx, dx), mul(dy, dy)),
                mul(dz, dz),
            ));
            let mut ok = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GT_OQ>(length, _mm256_setzero_ps()),
                _mm256_cmp_ps::<_CMP_LT_OQ>(length, set(f32::INFINITY)),
            );
            let (ux, uy, uz) = (
                _mm256_div_ps(dx, length),
                _mm256_div_ps(dy, length),
                _mm256_div_ps(dz, length),
            );
            let o = self.origin;
            let (max, min) = (f32_max, f32_min);
            let (mut t0, mut t1) = (_mm256_setzero_ps(), set(self.max_range_m));
            // The slab test, axis by axis: a ray parallel to an axis (|d| < 1e-12) misses unless the origin is
            // inside that slab.
            let tiny_x = _mm256_cmp_ps::<_CMP_LT_OQ>(abs(ux), set(1e-12));
            let tiny_y = _mm256_cmp_ps::<_CMP_LT_OQ>(abs(uy), set(1e-12));
            for (u, tiny, inside, [lo, hi], o) in [
                (ux, tiny_x, self.in_x, self.x_m, o.x),
                (uy, tiny_y, self.in_y, self.y_m, o.y),
            ] {
                if !inside {
                    ok = _mm256_andnot_ps(tiny, ok);
                }
                let a = _mm256_div_ps(set(lo - o), u);
                let b = _mm256_div_ps(set(hi - o), u);
                t0 = _mm256_blendv_ps(max(t0, _mm256_min_ps(a, b)), t0, tiny);
                t1 = _mm256_blendv_ps(min(t1, _mm256_max_ps(a, b)), t1, tiny);
            }
            // The band between the board and the ceiling.
            let descends = _mm256_cmp_ps::<_CMP_LT_OQ>(uz, _mm256_setzero_ps());
            let to_board = _mm256_add_ps(_mm256_div_ps(set(self.board_m - o.z), uz), set(1e-6));
            t1 = _mm256_blendv_ps(t1, min(t1, to_board), descends);
            if self.ceiling_m.is_finite() {
                let to_ceiling = _mm256_div_ps(set(self.board_m + self.ceiling_m - o.z), uz);
                t0 = _mm256_blendv_ps(t0, max(t0, to_ceiling), descends);
            }
            if self.above_band {
                ok = _mm256_and_ps(ok, descends);
            }
            Clipped {
                ok: _mm256_and_ps(ok, _mm256_cmp_ps::<_CMP_LT_OQ>(t0, t1)),
                unit: [ux, uy, uz],
                tiny: [tiny_x, tiny_y],
                t0,
                t1,
            }
        }

        /// The starts of eight rays.
        #[target_feature(enable = "avx2")]
        fn group(&self, directions: &[glam::Vec3]) -> StartLanes {
            let set = _mm256_set1_ps;
            let mul = _mm256_mul_ps;
            let Clipped {
                ok,
                unit: [ux, uy, uz],
                tiny: [tiny_x, tiny_y],
                t0,
                t1,
            } = self.clip(directions);
            let o = self.origin;
            // `Walk::start`.
            let g = &self.grid;
            let s = _mm256_add_ps(t0, set(1e-6));
            let (start_x, start_y) = (
                _mm256_add_ps(set(o.x), mul(ux, s)),
                _mm256_add_ps(set(o.y), mul(uy, s)),
            );
            let inv = set(1.0 / g.cell_size_m);
            let cell = |p: __m256, min_m: f32, lo: i32, hi: i32| {
                // `as i64` truncates; the rays kept start inside the rectangle, far inside the 32-bit range
                // (the bound only keeps other lanes' values defined).
                let v = mul(_mm256_sub_ps(p, set(min_m)), inv);
                let v = _mm256_min_ps(_mm256_max_ps(v, set(-1e9)), set(1e9));
                let i = _mm256_cvttps_epi32(v);
                _mm256_min_epi32(
                    _mm256_max_epi32(i, _mm256_set1_epi32(lo)),
                    _mm256_set1_epi32(hi - 1),
                )
            };
            let col = cell(start_x, g.x_min_m, self.col_lo, self.col_hi);
            let row = cell(start_y, g.y_min_m, self.row_lo, self.row_hi);
            let ahead_x = _mm256_cmp_ps::<_CMP_GE_OQ>(ux, _mm256_setzero_ps());
            let ahead_y = _mm256_cmp_ps::<_CMP_GE_OQ>(uy, _mm256_setzero_ps());
            let step = |ahead: __m256| {
                _mm256_blendv_epi8(
                    _mm256_set1_epi32(-1),
                    _mm256_set1_epi32(1),
                    _mm256_castps_si256(ahead),
                )
            };
            let (step_col, step_row) = (step(ahead_x), step(ahead_y));
            let boundary = |cell: __m256i, ahead: __m256, origin_m: f32| {
                let next = _mm256_sub_epi32(cell, _mm256_castps_si256(ahead));
                _mm256_add_ps(
                    set(origin_m),
                    mul(_mm256_cvtepi32_ps(next), set(g.cell_size_m)),
                )
            };
            let inf = set(f32::INFINITY);
            let cross = |o: f32, u: __m256, tiny: __m256, edge: __m256| {
                _mm256_blendv_ps(_mm256_div_ps(_mm256_sub_ps(edge, set(o)), u), inf, tiny)
            };
            let t_next_col = cross(o.x, ux, tiny_x, boundary(col, ahead_x, g.x_min_m));
            let t_next_row = cross(o.y, uy, tiny_y, boundary(row, ahead_y, g.y_min_m));
            let spacing = |u: __m256, tiny: __m256| {
                _mm256_blendv_ps(_mm256_div_ps(set(g.cell_size_m), abs(u)), inf, tiny)
            };
            let z_level = _mm256_add_ps(set(o.z), mul(uz, f32_max(t0, _mm256_setzero_ps())));
            let f = cast::<__m256, [f32; LANES]>;
            let i = cast::<__m256i, [i32; LANES]>;
            StartLanes {
                valid: _mm256_movemask_ps(ok) as u32,
                t0: f(t0),
                t1: f(t1),
                row: i(row),
                col: i(col),
                step_col: i(step_col),
                step_row: i(step_row),
                t_next_col: f(t_next_col),
                t_next_row: f(t_next_row),
                dt_col: f(spacing(ux, tiny_x)),
                dt_row: f(spacing(uy, tiny_y)),
                dz: f(uz),
                z_level: f(z_level),
            }
        }
    }

    impl StartLanes {
        /// Lane `k`'s start as `table_walk` returns it.
        fn walk(&self, k: usize, view: &ViewStart) -> TableWalk {
            let (row, col) = (i64::from(self.row[k]), i64::from(self.col[k]));
            let (step_col, step_row) = (i64::from(self.step_col[k]), i64::from(self.step_row[k]));
            let (row_lo, row_hi) = (i64::from(view.row_lo), i64::from(view.row_hi));
            let (col_lo, col_hi) = (i64::from(view.col_lo), i64::from(view.col_hi));
            let width = col_hi - col_lo;
            let grid_cols = view.grid.cols as i64;
            TableWalk {
                t0: self.t0[k],
                t1: self.t1[k],
                index: row * grid_cols + col,
                local: (row - row_lo) * width + col - col_lo,
                step_col,
                index_row_step: step_row * grid_cols,
                local_row_step: step_row * width,
                cols_left: if step_col > 0 {
                    col_hi - 1 - col
                } else {
                    col - col_lo
                },
                rows_left: if step_row > 0 {
                    row_hi - 1 - row
                } else {
                    row - row_lo
                },
                t_next_col: self.t_next_col[k],
                t_next_row: self.t_next_row[k],
                dt_col: self.dt_col[k],
                dt_row: self.dt_row[k],
                origin_z: view.origin.z,
                dz: self.dz[k],
                z_level: self.z_level[k],
            }
        }
    }

    /// The lane table with what every step compares against: its last index and the board's height.
    struct LaneCells<'a> {
        /// Not empty.
        cells: &'a [f32],
        last: __m256i,
        board_m: __m256,
    }

    impl Lanes {
        #[target_feature(enable = "avx2")]
        fn idle() -> Self {
            let (f, i) = (_mm256_setzero_ps(), _mm256_setzero_si256());
            Self {
                active: i,
                ray: [0; LANES],
                t1: f,
                t_enter: f,
                t_next_col: f,
                t_next_row: f,
                dt_col: f,
                dt_row: f,
                z_at_zero: f,
                z_per_m: f,
                origin_z: [0.0; LANES],
                dz: [0.0; LANES],
                local: i,
                step_col: i,
                local_row_step: i,
                cols_left: i,
                rows_left: i,
                in_unknown: i,
            }
        }

        /// Puts a ray's walk into `lane` (the ray, its start and the horizontal share of its direction), and
        /// starts what it gathers. The grid is far smaller than 2^31 cells, so its indices fit 32 bits.
        #[target_feature(enable = "avx2")]
        #[inline]
        fn load<const N: usize>(
            &mut self,
            lane: usize,
            &(ray, ref w, horizontal): &(usize, TableWalk, f32),
            gathered: &mut Gathered<N>,
        ) {
            let mask = lane_mask(lane);
            put_i(&mut self.active, mask, -1);
            self.ray[lane] = ray;
            let (z_at_zero, z_per_m) = if w.dz < 0.0 {
                (w.origin_z, w.dz)
            } else {
                (w.z_level, 0.0)
            };
            put_f(&mut self.t1, mask, w.t1);
            put_f(&mut self.t_enter, mask, w.t0);
            put_f(&mut self.t_next_col, mask, w.t_next_col);
            put_f(&mut self.t_next_row, mask, w.t_next_row);
            put_f(&mut self.dt_col, mask, w.dt_col);
            put_f(&mut self.dt_row, mask, w.dt_row);
            put_f(&mut self.z_at_zero, mask, z_at_zero);
            put_f(&mut self.z_per_m, mask, z_per_m);
            put_i(&mut self.local, mask, w.local as i32);
            put_i(&mut self.step_col, mask, w.step_col as i32);
            put_i(&mut self.local_row_step, mask, w.local_row_step as i32);
            put_i(&mut self.cols_left, mask, w.cols_left as i32);
            put_i(&mut self.rows_left, mask, w.rows_left as i32);
            put_i(&mut self.in_unknown, mask, 0);
            (self.origin_z[lane], self.dz[lane]) = (w.origin_z, w.dz);
            gathered.start(mask, horizontal);
        }

        /// One step of every lane: the one-ray walk's loop body, with selects for its branches.
        #[target_feature(enable = "avx2")]
        #[inline]
        fn step<const N: usize>(
            &mut self,
            walk: &RayWalk<'_, N>,
            table: &LaneCells<'_>,
            gathered: &mut Gathered<N>,
        ) -> Step {
            let along_col = _mm256_cmp_ps::<_CMP_LT_OQ>(self.t_next_col, self.t_next_row);
            let t = _mm256_blendv_ps(self.t_next_row, self.t_next_col, along_col);
            let t_exit = _mm256_blendv_ps(self.t1, t, _mm256_cmp_ps::<_CMP_LT_OQ>(t, self.t1));
            let z_low = _mm256_add_ps(self.z_at_zero, _mm256_mul_ps(self.z_per_m, t_exit));
            let height = _mm256_sub_ps(z_low, table.board_m);
            let cell = gather(table, self.local);
            let is_unknown = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_UNORD_Q>(cell, cell));
            let low = _mm256_cmp_ps::<_CMP_LE_OQ>(height, _mm256_set1_ps(1e-4));
            let on_board = _mm256_and_si256(self.active, _mm256_castps_si256(low));
            let under_top = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(height, cell));
            let on_column = _mm256_andnot_si256(on_board, _mm256_and_si256(self.active, under_top));
            let goes_on = _mm256_andnot_si256(_mm256_or_si256(on_board, on_column), self.active);
            let unknown = _mm256_and_si256(goes_on, is_unknown);
            let left = _mm256_andnot_si256(unknown, _mm256_and_si256(goes_on, self.in_unknown));
            let length = _mm256_sub_ps(t_exit, self.t_enter);
            let positive = _mm256_cmp_ps::<_CMP_GT_OQ>(length, _mm256_setzero_ps());
            let length_m = _mm256_and_ps(length, positive);
            self.in_unknown = _mm256_or_si256(unknown, _mm256_andnot_si256(left, self.in_unknown));
            gathered.cross(
                walk,
                _mm256_castsi256_ps(unknown),
                _mm256_castsi256_ps(left),
                length_m,
            );
            let mut s = Step {
                local: self.local,
                t_enter: self.t_enter,
                t_exit,
                on_board,
                on_column,
                ended: _mm256_setzero_si256(),
            };
            self.advance(&mut s, _mm256_castps_si256(along_col));
            s
        }
        /// Moves every lane into its next cell; marks the lanes whose rays end at their range or at the
        /// region's edge. A lane whose ray ended on the board or a column this step moves on too: its step
        /// keeps where it was, and it is refilled. So the next cell of a lane never waits on what this cell
        /// holds, and the next step's loads start before this step's have arrived.
        #[target_feature(enable = "avx2")]
        #[inline]
        fn advance(&mut self, s: &mut Step, along_col: __m256i) {
            let beyond = _mm256_cmp_ps::<_CMP_GE_OQ>(s.t_exit, self.t1);
            let at_range = _mm256_and_si256(self.active, _mm256_castps_si256(beyond));
            let moves = _mm256_andnot_si256(at_range, self.active);
            let by_col = _mm256_and_si256(moves, along_col);
            let by_row = _mm256_andnot_si256(along_col, moves);
            let (moves_f, by_col_f) = (_mm256_castsi256_ps(moves), _mm256_castsi256_ps(by_col));
            let by_row_f = _mm256_castsi256_ps(by_row);
            self.t_enter = _mm256_blendv_ps(self.t_enter, s.t_exit, moves_f);
            let next_col = _mm256_add_ps(self.t_next_col, self.dt_col);
            self.t_next_col = _mm256_blendv_ps(self.t_next_col, next_col, by_col_f);
            let next_row = _mm256_add_ps(self.t_next_row, self.dt_row);
            self.t_next_row = _mm256_blendv_ps(self.t_next_row, next_row, by_row_f);
            let step = _mm256_or_si256(
                _mm256_and_si256(by_col, self.step_col),
                _mm256_and_si256(by_row, self.local_row_step),
            );
            self.local = _mm256_add_epi32(self.local, step);
            // A mask is -1 in its lanes: adding it counts a step down.
            self.cols_left = _mm256_add_epi32(self.cols_left, by_col);
            self.rows_left = _mm256_add_epi32(self.rows_left, by_row);
            let zero = _mm256_setzero_si256();
            let off_region = _mm256_or_si256(
                _mm256_and_si256(by_col, _mm256_cmpgt_epi32(zero, self.cols_left)),
                _mm256_and_si256(by_row, _mm256_cmpgt_epi32(zero, self.rows_left)),
            );
            let stopped = _mm256_or_si256(s.on_board, s.on_column);
            s.ended = _mm256_or_si256(stopped, _mm256_or_si256(at_range, off_region));
        }

        /// How the ray in `lane` ended this step, and its distance along the ray.
        fn end_of<const N: usize>(
            &self,
            lane: usize,
            s: &Step,
            board_m: f32,
            walk: &RayWalk<'_, N>,
        ) -> (RayEnd, f32) {
            let cell = walk
                .columns
                .grid_index(walk.map, lane_i(s.local, lane) as usize);
            let t_exit = lane_f(s.t_exit, lane);
            if lane_i(s.on_board, lane) != 0 {
                let dz = self.dz[lane];
                let t_end = if dz < 0.0 {
                    let t_enter = lane_f(s.t_enter, lane);
                    ((board_m - self.origin_z[lane]) / dz).clamp(t_enter, t_exit)
                } else {
                    t_exit
                };
                (RayEnd::Board(cell), t_end)
            } else if lane_i(s.on_column, lane) != 0 {
                (RayEnd::Column(cell), t_exit)
            } else {
                (RayEnd::Open, t_exit)
            }
        }
    }

    /// Each lane's cell of the lane table; the cells of idle lanes, which may stand anywhere, are clamped
    /// into the table (their values are masked away).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn gather(table: &LaneCells<'_>, local: __m256i) -> __m256 {
        let index = _mm256_min_epi32(_mm256_max_epi32(local, _mm256_setzero_si256()), table.last);
        // SAFETY: every index is clamped into [0, len - 1] of a table that is not empty, and each reads
        // one f32 (scale 4).
        unsafe { _mm256_i32gather_ps::<4>(table.cells.as_ptr(), index) }
    }

    /// 1 - exp(-x) to second order for x = `rate` `length_m` `horizontal` (products in that order), clamped
    /// to [0, 1] as `f32::clamp` clamps: [`RayState::pass`]'s hidden-surface probability in every lane.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn hidden_surface_probability(rate: f32, length_m: __m256, horizontal: __m256) -> __m256 {
        let x = _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(rate), length_m), horizontal);
        let q = _mm256_sub_ps(x, _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5), x), x));
        let (zero, one) = (_mm256_setzero_ps(), _mm256_set1_ps(1.0));
        let q = _mm256_blendv_ps(q, zero, _mm256_cmp_ps::<_CMP_LT_OQ>(q, zero));
        _mm256_blendv_ps(q, one, _mm256_cmp_ps::<_CMP_GT_OQ>(q, one))
    }

    /// `vis` with its values below 1e-20 flushed to zero in the lanes that `passed`, as [`RayState::pass`]
    /// flushes them.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn flushed(passed: __m256, vis: __m256) -> __m256 {
        let tiny = _mm256_cmp_ps::<_CMP_LT_OQ>(vis, _mm256_set1_ps(1e-20));
        _mm256_blendv_ps(vis, _mm256_setzero_ps(), _mm256_and_ps(passed, tiny))
    }

    impl<const N: usize> Gathered<N> {
        #[target_feature(enable = "avx2")]
        fn idle() -> Self {
            let (zero, one) = (_mm256_setzero_ps(), _mm256_set1_ps(1.0));
            Self {
                horizontal: zero,
                vis: one,
                revealed: zero,
                run_ig: zero,
                rse_vis: one,
                in_run: zero,
                other_vis: [one; N],
                other_revealed: [zero; N],
            }
        }

        /// A new ray in the lane of `mask`, `horizontal` the horizontal share of its direction.
        #[target_feature(enable = "avx2")]
        #[inline]
        fn start(&mut self, mask: __m256i, horizontal: f32) {
            let RayState {
                vis,
                revealed,
                run_ig,
                rse_vis,
                in_run,
            } = RayState::start();
            put_f(&mut self.horizontal, mask, horizontal);
            put_f(&mut self.vis, mask, vis);
            put_f(&mut self.revealed, mask, revealed);
            put_f(&mut self.run_ig, mask, run_ig);
            put_f(&mut self.rse_vis, mask, rse_vis);
            put_f(
                &mut self.in_run,
                mask,
                f32::from_bits(0u32.wrapping_sub(u32::from(in_run))),
            );
            for k in 0..N {
                put_f(&mut self.other_vis[k], mask, 1.0);
                put_f(&mut self.other_revealed[k], mask, 0.0);
            }
        }

        /// [`RayState::pass`] and the other rates' pass in every lane at once: each lane computes what an
        /// unknown cell would do and keeps it where its ray crossed one.
        #[target_feature(enable = "avx2")]
        #[inline]
        fn cross(
            &mut self,
            walk: &RayWalk<'_, N>,
            unknown: __m256,
            left: __m256,
            length_m: __m256,
        ) {
            let passed = _mm256_or_ps(unknown, left);
            if _mm256_testz_ps(passed, passed) != 0 {
                return;
            }
            let c = &walk.constants;
            let one = _mm256_set1_ps(1.0);
            let q = hidden_surface_probability(c.hidden_surface_per_m, length_m, self.horizontal);
            let revealed = _mm256_add_ps(self.revealed, _mm256_mul_ps(self.vis, q));
            self.revealed = _mm256_blendv_ps(self.revealed, revealed, unknown);
            let vis = _mm256_mul_ps(self.vis, _mm256_sub_ps(one, q));
            self.vis = flushed(passed, _mm256_blendv_ps(self.vis, vis, unknown));
            self.in_run = _mm256_or_ps(unknown, _mm256_andnot_ps(passed, self.in_run));
            let cells = _mm256_div_ps(length_m, _mm256_set1_ps(c.cell_size_m));
            let ig = _mm256_mul_ps(
                _mm256_mul_ps(self.rse_vis, _mm256_set1_ps(c.h_unknown)),
                cells,
            );
            let run_ig = _mm256_andnot_ps(passed, self.run_ig);
            self.run_ig = _mm256_blendv_ps(run_ig, _mm256_add_ps(self.run_ig, ig), unknown);
            let through = if c.rse_visibility_uses_p {
                q
            } else {
                _mm256_sub_ps(one, q)
            };
            let rse_vis = _mm256_mul_ps(self.rse_vis, through);
            self.rse_vis = flushed(passed, _mm256_blendv_ps(self.rse_vis, rse_vis, unknown));
            for k in 0..N {
                let q = hidden_surface_probability(walk.rates_per_m[k], length_m, self.horizontal);
                let (vis, revealed) = (self.other_vis[k], self.other_revealed[k]);
                let more = _mm256_add_ps(revealed, _mm256_mul_ps(vis, q));
                self.other_revealed[k] = _mm256_blendv_ps(revealed, more, unknown);
                let less = _mm256_mul_ps(vis, _mm256_sub_ps(one, q));
                self.other_vis[k] = flushed(passed, _mm256_blendv_ps(vis, less, unknown));
            }
        }

        /// What the ray in `lane` gathered, with its end.
        fn outcome(&self, lane: usize, end: RayEnd, end_distance_m: f32) -> RayOutcome<N> {
            RayOutcome {
                end,
                end_distance_m,
                state: RayState {
                    vis: lane_f(self.vis, lane),
                    revealed: lane_f(self.revealed, lane),
                    run_ig: lane_f(self.run_ig, lane),
                    rse_vis: lane_f(self.rse_vis, lane),
                    in_run: lane_f(self.in_run, lane).to_bits() != 0,
                },
                other_vis: std::array::from_fn(|k| lane_f(self.other_vis[k], lane)),
                other_revealed: std::array::from_fn(|k| lane_f(self.other_revealed[k], lane)),
            }
        }
    }
}
