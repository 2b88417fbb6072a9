//! A frame's passes eight pixels at a time in AVX2 lanes: its world points and their sides of the interior's
//! boundary, each point's own cell, its pixels' surface links, and its footprints: the first test (a footprint
//! between cell centres when a frame is integrated, one that cannot reach a wanted cell when it is counted) and
//! the cover of the footprints whose box of cells is small (at most [`CoverGroup::BOX_CELLS`] a side).
//!
//! The passes are the same few multiplies and adds for every pixel, but as scalar code each pixel costs its
//! branches (an invalid pixel returns early, a link tests for a gap before the angle, a footprint picks one of
//! four half steps) and the vectors of a point's three coordinates. Here each lane is a pixel: the coordinates
//! are a vector each, the branches are masks and selects, and every lane does the scalar pass's arithmetic in
//! its order (no fused multiply-adds, the same comparisons, the same NaN rules), so every point, every link and
//! every footprint the lanes drop or cover is the scalar pass's, bit for bit; tests hold the two together.
//! Without AVX2, or off x86-64, the scalar passes run. Measured inside `vpush map` (docs/performance.md): the
//! points, links and first test took a 640 x 480 frame's integration to 0.7 to 0.8 times the scalar passes'
//! time, and the sides, the points' cells and the cover to 0.68 to 0.74 times that again.
//!
//! One of the five modules of vpush with `unsafe` code (with `vpush-learn`'s SIMD dispatch and dense products, `vpush-views`' ray
//! lanes and `vpush-sim`'s span lanes): a function compiled for AVX2 may be called only once the CPU is known to have it. The vectors
//! are loaded from and stored to slices through `bytemuck`, so no pointer is read.
#![allow(unsafe_code)]

use glam::{Affine3A, Vec3};

use super::footprint::SurfaceTest;
use super::side::InteriorSide;
use crate::DepthImage;

pub(super) use vpush_core::cpu::has_avx2;

/// One image row's world points by coordinate: NaN where the pixel is invalid or its point outside the z band.
pub(super) struct PointRow<'a> {
    pub(super) x: &'a mut [f32],
    pub(super) y: &'a mut [f32],
    pub(super) z: &'a mut [f32],
}

/// What a row's points are made from: its depths, the rays' x by column and the row's ray y, the pose and the
/// z band.
pub(super) struct RowFrame<'a> {
    pub(super) depth: &'a [f32],
    pub(super) ray_x: &'a [f32],
    pub(super) ray_y: f32,
    pub(super) world_from_camera: &'a Affine3A,
    pub(super) z_band: [f32; 2],
}

impl RowFrame<'_> {
    /// The world point of column `u`, or NaN: what the scalar pass has always computed
    /// (`world_from_camera.transform_point3(ray * d)` for a valid depth in the z band).
    #[inline(always)]
    fn point(&self, u: usize) -> (bool, Vec3) {
        let d = self.depth[u];
        if !DepthImage::is_valid_depth(d) {
            return (false, Vec3::NAN);
        }
        let ray = Vec3::new(self.ray_x[u], self.ray_y, 1.0);
        let p = self.world_from_camera.transform_point3(ray * d);
        let [z_lo, z_hi] = self.z_band;
        (
            true,
            if p.z >= z_lo && p.z <= z_hi {
                p
            } else {
                Vec3::NAN
            },
        )
    }

    /// Columns `from..` of the row, one pixel at a time; returns how many of them were valid.
    fn points_one_at_a_time(&self, out: &mut PointRow<'_>, from: usize) -> usize {
        let mut valid = 0;
        for u in from..self.depth.len() {
            let (is_valid, p) = self.point(u);
            valid += usize::from(is_valid);
            (out.x[u], out.y[u], out.z[u]) = (p.x, p.y, p.z);
        }
        valid
    }

    /// The row's points into `out`; returns how many pixels were valid.
    pub(super) fn points(&self, out: &mut PointRow<'_>, lanes: bool) -> usize {
        #[cfg(target_arch = "x86_64")]
        if lanes {
            // SAFETY: `lanes` is set only where `has_avx2` said the CPU has AVX2, the only feature the lanes
            // are compiled for.
            let (valid, done) = unsafe { avx2::points(self, out) };
            return valid + self.points_one_at_a_time(out, done);
        }
        let _ = lanes;
        self.points_one_at_a_time(out, 0)
    }
}

/// The points of two rows by coordinate, and which side of the interior's boundary each pixel is on: what a
/// row's links read.
#[derive(Clone, Copy)]
pub(super) struct LinkRow<'a> {
    pub(super) x: &'a [f32],
    pub(super) y: &'a [f32],
    pub(super) z: &'a [f32],
    pub(super) inside: &'a [bool],
}

impl LinkRow<'_> {
    #[inline(always)]
    fn point(&self, u: usize) -> Vec3 {
        Vec3::new(self.x[u], self.y[u], self.z[u])
    }
}

/// Whether pixel `a` of row `from` and pixel `b` of row `to` lie on one surface: the scalar rule.
#[inline(always)]
fn linked_at(test: &SurfaceTest, from: LinkRow<'_>, a: usize, to: LinkRow<'_>, b: usize) -> bool {
    from.inside[a] == to.inside[b] && test.linked(from.point(a), to.point(b))
}

/// The links of one row: `right[u]`, pixel `u` with pixel `u + 1` (false at the last column), and `down[u]`,
/// pixel `u` with the pixel below it in `next` (all false on the last row, where `next` is None).
pub(super) fn link_row(
    test: &SurfaceTest,
    row: LinkRow<'_>,
    next: Option<LinkRow<'_>>,
    (right, down): (&mut [bool], &mut [bool]),
    lanes: bool,
) {
    let w = right.len();
    #[cfg(target_arch = "x86_64")]
    // SAFETY: as in `RowFrame::points`.
    let done = if lanes {
        unsafe { avx2::link_row(test, row, next, right, down) }
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let done = {
        let _ = lanes;
        0
    };
    for u in done..w {
        right[u] = u + 1 < w && linked_at(test, row, u, row, u + 1);
        down[u] = next.is_some_and(|next| linked_at(test, row, u, next, u));
    }
}

/// What the lanes read to tell, eight pixels at a time, which footprints need covering and to cover the small
/// ones: the points by coordinate, the depths, the grid's origin and scale, and, for an integrated frame, its
/// link tables. Only the pixels they keep are covered (19 to 30 % of a frame's valid pixels at 640 x 480
/// integrated), and of those the lanes cover those whose box is small ([`Self::cover_kept`]), the scalar
/// pass the rest; a counted frame asks for its pixels' reach boxes instead ([`Self::count_boxes`]).
// Off x86-64 only the scalar passes run, and no lane reads these.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(super) struct FootprintLanes<'a> {
    pub(super) x: &'a [f32],
    pub(super) y: &'a [f32],
    /// The points' z, which only the cover reads ([`Self::cover_kept`]).
    pub(super) z: &'a [f32],
    pub(super) depth: &'a [f32],
    /// A linked frame's link tables, right and down: the lanes drop the pixels whose footprint holds no cell
    /// centre. None for a counted frame, whose links are tested where asked for.
    pub(super) links: Option<[&'a [bool]; 2]>,
    pub(super) width: usize,
    pub(super) half_u: Vec3,
    pub(super) half_v: Vec3,
    /// The grid the pixels' points fall on, and its cells per metre.
    pub(super) grid: crate::GridGeometry,
    pub(super) inv_cell: f32,
    /// The largest |x| or |y| a half step to a linked neighbour can have, with a margin for rounding: links
    /// span at most `max_neighbour_gap_m`, so a half step (half a link, or a quarter of two) at most half of
    /// it. Caps the linked cases of [`Self::count_boxes`], so that a pixel at a depth jump does not get a box
    /// the size of the jump.
    pub(super) max_linked_step_m: f32,
}

/// Eight pixels' boxes of cells (rows `r0..=r1`, columns `c0..=c1`) that hold every cell a pixel's footprint
/// may cover (each half step bounded by the largest of its link cases, as the footprint pass's reach test
/// bounds it, but with the linked cases capped at [`FootprintLanes::max_linked_step_m`]), and the index of
/// the cell its point falls in (-1 for none). `sure`: the pixels with a point whose
/// values were in the lanes' range (their boxes hold); `unsure`: those with a point but out of range, left
/// to the scalar test.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct CountBoxes {
    pub(super) r0: [i32; FootprintLanes::LANES],
    pub(super) r1: [i32; FootprintLanes::LANES],
    pub(super) c0: [i32; FootprintLanes::LANES],
    pub(super) c1: [i32; FootprintLanes::LANES],
    pub(super) cell: [i32; FootprintLanes::LANES],
    pub(super) sure: u32,
    pub(super) unsure: u32,
}

/// The cells under the footprints of eight pixels, found in lanes ([`FootprintLanes::cover_kept`]): for each
/// offset `(dr, dc)` of the group's largest box (row-major, `rows x cols`), each lane's cell at that offset of
/// its own box and the height there; and for each lane, a bit per offset whose cell its footprint covers on
/// the pixel's side of the interior's boundary. A lane's offsets in order are its box's cells in the footprint
/// pass's order.
#[derive(Clone, Debug)]
pub(super) struct CoverGroup {
    pub(super) rows: usize,
    pub(super) cols: usize,
    pub(super) index: [[i32; FootprintLanes::LANES]; CoverGroup::OFFSETS],
    pub(super) z: [[f32; FootprintLanes::LANES]; CoverGroup::OFFSETS],
    /// Lane `k`'s covered offsets, bit `slot` each: a lane's touches are found by its set bits, not by a test
    /// of every offset of the group's box (criterion's `integrate/320x240` 0.99 -> 0.94 ms).
    pub(super) covered: [u32; FootprintLanes::LANES],
    /// The kept lanes left to the footprint pass: a box of more than [`CoverGroup::BOX_CELLS`] cells a side,
    /// or values out of the lanes' range.
    pub(super) scalar: u32,
}

impl CoverGroup {
    /// Cells a side of the largest box the lanes cover. At 640 x 480, 83 to 93 % of the covered footprints
    /// have a box of at most two a side; at 320 x 240 most have larger ones. Limits of 6 and 8 were no faster.
    pub(super) const BOX_CELLS: usize = 4;
    const OFFSETS: usize = Self::BOX_CELLS * Self::BOX_CELLS;

    pub(super) fn new() -> Self {
        Self {
            rows: 0,
            cols: 0,
            index: [[0; FootprintLanes::LANES]; Self::OFFSETS],
            z: [[0.0; FootprintLanes::LANES]; Self::OFFSETS],
            covered: [0; FootprintLanes::LANES],
            scalar: 0,
        }
    }
}

impl FootprintLanes<'_> {
    /// Pixels a group of lanes covers at once.
    pub(super) const LANES: usize = 8;

    /// The pixels among `i..i + 8` that the footprint pass must cover, as a bit each, and the cells the small
    /// footprints among them cover, in `out` ([`CoverGroup`]; `out` is left as it was where no bit is set).
    ///
    /// A bit is clear only where the pass would return before touching a cell (a pixel with no point, or a
    /// footprint between cell centres), by the same arithmetic; it is set where the values are too large for
    /// the lanes' integer conversion to be the pass's. The cover follows the pass's arithmetic too (its half
    /// steps, box, quadrilateral and the heights in its two triangles), with the pixels' sides `inside` and the
    /// interior `region`, and leaves the large boxes to the pass (`out.scalar`). One call computes the half
    /// steps and boxes once for both. Without the link tables every pixel is kept and left to the pass. The
    /// pixels must have neighbours on all four sides.
    #[inline]
    pub(super) fn cover_kept(
        &self,
        i: usize,
        (inside, region): (&[bool], crate::CellRect),
        out: &mut CoverGroup,
    ) -> u32 {
        match self.links {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the lanes exist only where `has_avx2` said the CPU has AVX2 (`where_supported`).
            Some(links) => unsafe { avx2::cover_kept(self, links, i, (inside, region), out) },
            _ => {
                let _ = (i, inside, region);
                out.rows = 0;
                out.cols = 0;
                out.scalar = 0xff;
                0xff
            }
        }
    }

    /// The boxes of pixels `i..i + 8` ([`CountBoxes`]): the bounds in lanes (their floors were a third of the
    /// oracle's pass as scalar code). Without the lanes every pixel is unsure. The pixels must have neighbours
    /// on all four sides.
    #[inline]
    pub(super) fn count_boxes(&self, i: usize) -> CountBoxes {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: the lanes exist only where `has_avx2` said the CPU has AVX2 (`where_supported`).
            unsafe { avx2::count_boxes(self, i) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = i;
            CountBoxes {
                unsure: 0xff,
                ..CountBoxes::default()
            }
        }
    }

    /// The lanes, where the CPU runs them (None: every pixel goes through the footprint pass).
    pub(super) fn where_supported(self) -> Option<Self> {
        has_avx2().then_some(self)
    }
}

/// The points of a band of pixels by coordinate, their sides, and the grid and region they fall on: what step
/// 2 (each point touches its own cell) reads, eight pixels at a time. Only where the CPU has AVX2
/// ([`Self::where_supported`]).
// Off x86-64 only the scalar passes run, and no lane reads these.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(super) struct PointCells<'a> {
    pub(super) x: &'a [f32],
    pub(super) y: &'a [f32],
    pub(super) inside: &'a [bool],
    pub(super) grid: crate::GridGeometry,
    pub(super) region: crate::CellRect,
}

impl PointCells<'_> {
    /// Points a call reads at once.
    pub(super) const LANES: usize = 8;

    /// The lanes, where the CPU runs them (None: every point goes through the scalar test).
    pub(super) fn where_supported(self) -> Option<Self> {
        has_avx2().then_some(self)
    }

    /// For pixels `i..i + 8`: the index of each point's cell as [`crate::GridGeometry::cell_of`] finds it, and
    /// a bit per pixel whose point has a cell, on the pixel's own side of the interior's boundary (where
    /// step 2's scalar test touches it).
    #[inline]
    pub(super) fn observed(&self, i: usize) -> ([i32; PointCells::LANES], u32) {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: the lanes exist only where `has_avx2` said the CPU has AVX2 (`where_supported`).
            unsafe { avx2::observed_cells(self, i) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = i;
            ([0; PointCells::LANES], 0)
        }
    }
}

/// Each point's side of the interior's boundary for a row of points by coordinate (`inside[u]` false where the
/// pixel has no point), eight pixels at a time where `lanes`, by [`InteriorSide::inside`]'s arithmetic, so
/// every side is the scalar one. A wall's face lies on the boundary, so its points all take the nudge.
pub(super) fn row_sides(
    side: &InteriorSide,
    camera_origin: Vec3,
    [x, y, z]: [&[f32]; 3],
    inside: &mut [bool],
    lanes: bool,
) {
    let scalar = |u: usize| side.of_point(Vec3::new(x[u], y[u], z[u]), camera_origin);
    #[cfg(target_arch = "x86_64")]
    // SAFETY: as in `RowFrame::points`.
    let done = if lanes {
        unsafe { avx2::row_sides(side, camera_origin, [x, y, z], inside) }
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let done = {
        let _ = lanes;
        0
    };
    for (u, inside) in inside.iter_mut().enumerate().skip(done) {
        *inside = scalar(u);
    }
}

/// How a frame's observed cells update the map's layers (`OccupancyHeightMap::observe_cell`): the board's
/// world z, the height above it that is a hit, the log-odds steps and bounds, and whether a cell keeps its
/// highest height (`HeightUpdate::Max`) or takes the latest.
pub(super) struct ObserveRule {
    pub(super) board_top_z_m: f32,
    pub(super) occupied_height_m: f32,
    pub(super) log_odds_hit: f32,
    pub(super) log_odds_miss: f32,
    pub(super) log_odds_min: f32,
    pub(super) log_odds_max: f32,
    pub(super) keep_highest: bool,
}

/// The map's layers a frame's observations write.
pub(super) struct MapLayers<'a> {
    pub(super) log_odds: &'a mut [f32],
    pub(super) observations: &'a mut [u16],
    pub(super) height_m: &'a mut [f32],
    pub(super) labels: &'a mut [u16],
}

/// Step 4 eight cells at a time: each touched cell of `cells` updates `layers` by `rule`, as
/// `OccupancyHeightMap::observe_cell` updates it, and is left untouched for the next frame. One update per cell
/// in any order is the same map, so the cells go in groups of eight along the grid. Returns the cells updated
/// as hits. Leaves touched the cells it does not do, for the scalar drain: a group that the grid's end cuts
/// short, and every cell where the CPU has no AVX2.
pub(super) fn observe_touched(
    cells: &mut super::CellTops,
    layers: &mut MapLayers<'_>,
    rule: &ObserveRule,
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU has AVX2, the only feature the lanes are compiled for.
        return unsafe { avx2::observe_touched(cells, layers, rule) };
    }
    let _ = (cells, layers, rule);
    0
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use vpush_core::cpu::avx2::narrow_mask as narrow;

    use super::{
        CountBoxes, CoverGroup, FootprintLanes, InteriorSide, LinkRow, MapLayers, ObserveRule,
        PointCells, PointRow, RowFrame, SurfaceTest,
    };

    const LANES: usize = 8;

    /// Eight floats from `s[at..]`, one bounds check and one unaligned load.
    #[inline(always)]
    fn load(s: &[f32], at: usize) -> __m256 {
        bytemuck::pod_read_unaligned(bytemuck::cast_slice(&s[at..at + LANES]))
    }

    #[inline(always)]
    fn store(s: &mut [f32], at: usize, v: __m256) {
        bytemuck::cast_slice_mut(&mut s[at..at + LANES]).copy_from_slice(bytemuck::bytes_of(&v));
    }

    /// The row's points eight columns at a time, as far as whole groups of eight go; returns how many were
    /// valid and the first column not done.
    #[target_feature(enable = "avx2")]
    pub(super) fn points(frame: &RowFrame<'_>, out: &mut PointRow<'_>) -> (usize, usize) {
        let m = frame.world_from_camera;
        let (xa, ya, za, t) = (
            m.matrix3.x_axis,
            m.matrix3.y_axis,
            m.matrix3.z_axis,
            m.translation,
        );
        let set = _mm256_set1_ps;
        let ray_y = set(frame.ray_y);
        let (z_lo, z_hi) = (set(frame.z_band[0]), set(frame.z_band[1]));
        let (zero, inf, nan) = (set(0.0), set(f32::INFINITY), set(f32::NAN));
        let (mut valid, w) = (0, frame.depth.len());
        let mut u = 0;
        while u + LANES <= w {
            let d = load(frame.depth, u);
            // `is_valid_depth`: finite and positive, which for a positive depth is below infinity.
            let is_valid = _mm256_and_ps(
                _mm256_cmp_ps(d, zero, _CMP_GT_OQ),
                _mm256_cmp_ps(d, inf, _CMP_LT_OQ),
            );
            valid += _mm256_movemask_ps(is_valid).count_ones() as usize;
            // `ray * d`: the ray's z is 1, so its product is the depth itself.
            let (rx, ry, rz) = (
                _mm256_mul_ps(load(frame.ray_x, u), d),
                _mm256_mul_ps(ray_y, d),
                d,
            );
            // `transform_point3`: ((x_axis * x + y_axis * y) + z_axis * z) + translation, per coordinate.
            let coordinate = |a: f32, b: f32, c: f32, t: f32| {
                let sum = _mm256_add_ps(_mm256_mul_ps(set(a), rx), _mm256_mul_ps(set(b), ry));
                _mm256_add_ps(_mm256_add_ps(sum, _mm256_mul_ps(set(c), rz)), set(t))
            };
            let px = coordinate(xa.x, ya.x, za.x, t.x);
            let py = coordinate(xa.y, ya.y, za.y, t.y);
            let pz = coordinate(xa.z, ya.z, za.z, t.z);
            let in_band = _mm256_and_ps(
                _mm256_cmp_ps(pz, z_lo, _CMP_GE_OQ),
                _mm256_cmp_ps(pz, z_hi, _CMP_LE_OQ),
            );
            let keep = _mm256_and_ps(is_valid, in_band);
            store(out.x, u, _mm256_blendv_ps(nan, px, keep));
            store(out.y, u, _mm256_blendv_ps(nan, py, keep));
            store(out.z, u, _mm256_blendv_ps(nan, pz, keep));
            u += LANES;
        }
        (valid, u)
    }

    /// Eight `inside` flags as lanes of 0 or 1.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn inside_lanes(inside: &[bool], at: usize) -> __m256i {
        let bytes: u64 =
            bytemuck::pod_read_unaligned(bytemuck::cast_slice(&inside[at..at + LANES]));
        _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(bytes as i64))
    }

    /// Eight points of a row and their sides, loaded once for both of their links.
    struct GroupPoints {
        x: __m256,
        y: __m256,
        z: __m256,
        inside: __m256i,
    }

    /// What every link of a frame compares against, as vectors: made once per row, not per group.
    struct LinkConstants {
        origin: [__m256; 3],
        half: __m256,
        cos_sq: __m256,
        max_gap_sq: __m256,
    }

    impl LinkConstants {
        #[target_feature(enable = "avx2")]
        fn of(test: &SurfaceTest) -> Self {
            let set = _mm256_set1_ps;
            let o = test.camera_origin;
            Self {
                origin: [set(o.x), set(o.y), set(o.z)],
                half: set(0.5),
                cos_sq: set(test.max_cos_to_ray * test.max_cos_to_ray),
                max_gap_sq: set(test.max_gap_sq),
            }
        }
    }

    impl GroupPoints {
        #[target_feature(enable = "avx2")]
        #[inline]
        fn load(row: &LinkRow<'_>, at: usize) -> Self {
            Self {
                x: load(row.x, at),
                y: load(row.y, at),
                z: load(row.z, at),
                inside: inside_lanes(row.inside, at),
            }
        }
    }

    /// [`SurfaceTest::linked`] of eight pairs of points, and their sides equal, as a bit per lane: every term
    /// computed as the scalar rule computes it, the early returns as masks.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn linked(c: &LinkConstants, a: &GroupPoints, b: &GroupPoints) -> u32 {
        let (ax, ay, az) = (a.x, a.y, a.z);
        let (bx, by, bz) = (b.x, b.y, b.z);
        let (gx, gy, gz) = (
            _mm256_sub_ps(bx, ax),
            _mm256_sub_ps(by, ay),
            _mm256_sub_ps(bz, az),
        );
        // `length_squared` and `dot`: (x * x' + y * y') + z * z'.
        let dot = |x: __m256, y: __m256, z: __m256, x2: __m256, y2: __m256, z2: __m256| {
            let xy = _mm256_add_ps(_mm256_mul_ps(x, x2), _mm256_mul_ps(y, y2));
            _mm256_add_ps(xy, _mm256_mul_ps(z, z2))
        };
        let gap_sq = dot(gx, gy, gz, gx, gy, gz);
        let [ox, oy, oz] = c.origin;
        let mid = |p: __m256, q: __m256, o: __m256| {
            _mm256_sub_ps(_mm256_mul_ps(c.half, _mm256_add_ps(p, q)), o)
        };
        let (rx, ry, rz) = (mid(ax, bx, ox), mid(ay, by, oy), mid(az, bz, oz));
        let along = dot(gx, gy, gz, rx, ry, rz);
        let ray_sq = dot(rx, ry, rz, rx, ry, rz);
        let bound = _mm256_mul_ps(_mm256_mul_ps(c.cos_sq, gap_sq), ray_sq);
        let across = _mm256_cmp_ps(_mm256_mul_ps(along, along), bound, _CMP_LE_OQ);
        // Not NaN at either end, and not `gap_sq > max_gap_sq` (true where the gap is NaN, as `!(x > y)` is).
        let ends = _mm256_and_ps(
            _mm256_cmp_ps(ax, ax, _CMP_ORD_Q),
            _mm256_cmp_ps(bx, bx, _CMP_ORD_Q),
        );
        let near = _mm256_cmp_ps(gap_sq, c.max_gap_sq, _CMP_NGT_UQ);
        let same_side = _mm256_castsi256_ps(_mm256_cmpeq_epi32(a.inside, b.inside));
        let all = _mm256_and_ps(_mm256_and_ps(ends, near), _mm256_and_ps(across, same_side));
        _mm256_movemask_ps(all) as u32
    }

    /// The row's links eight columns at a time, as far as whole groups of eight go with a right neighbour for
    /// each; returns the first column not done. Each group's points are loaded once for both links.
    #[target_feature(enable = "avx2")]
    pub(super) fn link_row(
        test: &SurfaceTest,
        row: LinkRow<'_>,
        next: Option<LinkRow<'_>>,
        right: &mut [bool],
        down: &mut [bool],
    ) -> usize {
        let c = LinkConstants::of(test);
        let w = right.len();
        let mut u = 0;
        while u + LANES < w {
            let here = GroupPoints::load(&row, u);
            if no_point(here.x) {
                // No pixel of the group has a point, and a pixel without one is linked to none.
                put_flags(&mut right[u..u + LANES], 0);
                put_flags(&mut down[u..u + LANES], 0);
                u += LANES;
                continue;
            }
            let to_right = linked(&c, &here, &GroupPoints::load(&row, u + 1));
            let to_below = next.map_or(0, |next| linked(&c, &here, &GroupPoints::load(&next, u)));
            put_flags(&mut right[u..u + LANES], to_right);
            put_flags(&mut down[u..u + LANES], to_below);
            u += LANES;
        }
        u
    }

    /// Eight flags from a bit per lane (a movemask's eight bits): one copy of eight bytes from [`SPREAD`]. A
    /// loop of eight shifts and byte stores was 7 % of the samples of `vpush map`'s integration and rendering
    /// at 640 x 480 (the sides' and the links' three tables).
    #[inline(always)]
    fn put_flags(flags: &mut [bool], bits: u32) {
        flags[..LANES].copy_from_slice(&SPREAD[(bits & 0xff) as usize]);
    }

    /// Each byte's eight bits as eight flags, bit `k` in flag `k`.
    static SPREAD: [[bool; LANES]; 256] = {
        let mut table = [[false; LANES]; 256];
        let mut bits = 0;
        while bits < 256 {
            let mut k = 0;
            while k < LANES {
                table[bits][k] = (bits >> k) & 1 == 1;
                k += 1;
            }
            bits += 1;
        }
        table
    };

    /// Whether no lane of a group's x has a point (all NaN): then every pass has nothing to do for the group.
    /// Where a frame sees beyond the map's z band, whole runs of pixels have none, and a test of eight lanes
    /// costs less than any pass's arithmetic on them (integration at 640 x 480 took 0.87 to 0.90 times as
    /// long with these tests in the links and the footprints, and 0.97 times that again with the test in the
    /// points' cells).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn no_point(x: __m256) -> bool {
        _mm256_movemask_ps(_mm256_cmp_ps(x, x, _CMP_ORD_Q)) == 0
    }

    /// Eight link flags as a mask of all-ones lanes.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn flag_mask(flags: &[bool], at: usize) -> __m256 {
        let lanes = inside_lanes(flags, at);
        _mm256_castsi256_ps(_mm256_cmpgt_epi32(lanes, _mm256_setzero_si256()))
    }

    /// `x.floor()` as an integer, as `floor_i32` computes it for values inside the `i32` range.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn floor(x: __m256) -> __m256i {
        let t = _mm256_cvttps_epi32(x);
        let above = _mm256_castps_si256(_mm256_cmp_ps(_mm256_cvtepi32_ps(t), x, _CMP_GT_OQ));
        // An all-ones lane is -1.
        _mm256_add_epi32(t, above)
    }

    /// The flags of a kept pixel's links, as masks: left, right, up and down.
    struct LinkMasks {
        left: __m256,
        right: __m256,
        up: __m256,
        down: __m256,
    }

    impl LinkMasks {
        #[target_feature(enable = "avx2")]
        #[inline]
        fn at([right, down]: [&[bool]; 2], i: usize, w: usize) -> Self {
            Self {
                left: flag_mask(right, i - 1),
                right: flag_mask(right, i),
                up: flag_mask(down, i - w),
                down: flag_mask(down, i),
            }
        }
    }

    /// One coordinate (`s`, the pixel's own `p`) of the footprint pass's `half_step` along an image axis:
    /// (back, ahead) -> the central difference, half the way ahead, half the way back, or the fronto-parallel
    /// half pixel (`fronto`) at the pixel's depth; neighbours `before` and `after`.
    #[target_feature(enable = "avx2")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn half_step(
        (back, ahead): (__m256, __m256),
        (before, after): (usize, usize),
        fronto: f32,
        depth: __m256,
        p: __m256,
        s: &[f32],
    ) -> __m256 {
        let set = _mm256_set1_ps;
        let (b, a) = (load(s, before), load(s, after));
        let both = _mm256_mul_ps(set(0.25), _mm256_sub_ps(a, b));
        let only_ahead = _mm256_mul_ps(set(0.5), _mm256_sub_ps(a, p));
        let only_back = _mm256_mul_ps(set(0.5), _mm256_sub_ps(p, b));
        let neither = _mm256_mul_ps(set(fronto), depth);
        let one = _mm256_blendv_ps(
            _mm256_blendv_ps(neither, only_back, back),
            only_ahead,
            ahead,
        );
        _mm256_blendv_ps(one, both, _mm256_and_ps(back, ahead))
    }

    /// The footprint's box in grid coordinates: its point's grid coordinates and half extents, `(gx, gy, ex,
    /// ey)`, as the pass computes them from the half steps' x and y.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn footprint_extent(
        f: &FootprintLanes<'_>,
        (px, py): (__m256, __m256),
        [du_x, du_y, dv_x, dv_y]: [__m256; 4],
    ) -> [__m256; 4] {
        let (gx, gy) = grid_point(f, px, py);
        let inv_cell = _mm256_set1_ps(f.inv_cell);
        let ex = _mm256_mul_ps(_mm256_add_ps(abs(du_x), abs(dv_x)), inv_cell);
        let ey = _mm256_mul_ps(_mm256_add_ps(abs(du_y), abs(dv_y)), inv_cell);
        [gx, gy, ex, ey]
    }

    /// A group's footprints before their cells, as the pass computes them: the points' x and y, the depths,
    /// the link masks along the image's rows and columns, the half steps' x and y along both, and the boxes'
    /// grid coordinates and half extents `[gx, gy, ex, ey]`.
    struct Extents {
        p: [__m256; 2],
        depth: __m256,
        links: [(__m256, __m256); 2],
        du: [__m256; 2],
        dv: [__m256; 2],
        g: [__m256; 4],
    }

    /// The [`Extents`] of pixels `i..i + 8`.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn extents(f: &FootprintLanes<'_>, links: [&[bool]; 2], i: usize) -> Extents {
        let w = f.width;
        let (px, py) = (load(f.x, i), load(f.y, i));
        let depth = load(f.depth, i);
        let m = LinkMasks::at(links, i, w);
        let (u_links, v_links) = ((m.left, m.right), (m.up, m.down));
        let du_x = half_step(u_links, (i - 1, i + 1), f.half_u.x, depth, px, f.x);
        let du_y = half_step(u_links, (i - 1, i + 1), f.half_u.y, depth, py, f.y);
        let dv_x = half_step(v_links, (i - w, i + w), f.half_v.x, depth, px, f.x);
        let dv_y = half_step(v_links, (i - w, i + w), f.half_v.y, depth, py, f.y);
        Extents {
            p: [px, py],
            depth,
            links: [u_links, v_links],
            du: [du_x, du_y],
            dv: [dv_x, dv_y],
            g: footprint_extent(f, (px, py), [du_x, du_y, dv_x, dv_y]),
        }
    }

    /// [`FootprintLanes::cover_kept`].
    #[target_feature(enable = "avx2")]
    pub(super) fn cover_kept(
        f: &FootprintLanes<'_>,
        links: [&[bool]; 2],
        i: usize,
        (inside, region): (&[bool], crate::CellRect),
        out: &mut CoverGroup,
    ) -> u32 {
        if no_point(load(f.x, i)) {
            // The pass returns at once for each pixel.
            return 0;
        }
        let e = extents(f, links, i);
        let kept = may_hold_a_centre(&e);
        if kept != 0 {
            cover_group(f, &e, i, kept, (inside, region), out);
        }
        kept
    }

    /// A bit per lane whose footprint may hold a cell centre: clear only where the pass returns before any
    /// cell, by its arithmetic.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn may_hold_a_centre(e: &Extents) -> u32 {
        let [gx, gy, ex, ey] = e.g;
        // The pass returns where (floor(g + e) as f32) < g - e on either axis.
        let between = |g: __m256, e: __m256| {
            let last = _mm256_cvtepi32_ps(floor(_mm256_add_ps(g, e)));
            _mm256_cmp_ps(last, _mm256_sub_ps(g, e), _CMP_LT_OQ)
        };
        let returns = _mm256_or_ps(between(gx, ex), between(gy, ey));
        let in_range = in_range(e.g);
        let px = e.p[0];
        let has_point = _mm256_cmp_ps(px, px, _CMP_ORD_Q);
        let dropped = _mm256_and_ps(_mm256_and_ps(in_range, returns), has_point);
        let no_point = _mm256_cmp_ps(px, px, _CMP_UNORD_Q);
        !(_mm256_movemask_ps(_mm256_or_ps(dropped, no_point)) as u32) & 0xff
    }

    /// A footprint's quadrilateral, `p - du - dv`, `p + du - dv`, `p + du + dv`, `p - du + dv`, in grid
    /// coordinates (x, y) and world z, corner by corner, as the pass computes it.
    struct Quad {
        gx: [__m256; 4],
        gy: [__m256; 4],
        z: [__m256; 4],
    }

    /// The cells the footprints of the `kept` lanes of group `i` with extents `e` cover (see
    /// [`FootprintLanes::cover_kept`]).
    #[target_feature(enable = "avx2")]
    fn cover_group(
        f: &FootprintLanes<'_>,
        e: &Extents,
        i: usize,
        kept: u32,
        (inside, region): (&[bool], crate::CellRect),
        out: &mut CoverGroup,
    ) {
        let w = f.width;
        let pz = load(f.z, i);
        let [u_links, v_links] = e.links;
        let du_z = half_step(u_links, (i - 1, i + 1), f.half_u.z, e.depth, pz, f.z);
        let dv_z = half_step(v_links, (i - w, i + w), f.half_v.z, e.depth, pz, f.z);
        let p = [e.p[0], e.p[1], pz];
        let (du, dv) = ([e.du[0], e.du[1], du_z], [e.dv[0], e.dv[1], dv_z]);
        let [gx, gy, ex, ey] = e.g;
        let ints = _mm256_set1_epi32;
        let one = ints(1);
        let r0 = _mm256_max_epi32(_mm256_add_epi32(floor(_mm256_sub_ps(gy, ey)), one), ints(0));
        let c0 = _mm256_max_epi32(_mm256_add_epi32(floor(_mm256_sub_ps(gx, ex)), one), ints(0));
        let r1 = _mm256_min_epi32(floor(_mm256_add_ps(gy, ey)), ints(f.grid.rows as i32 - 1));
        let c1 = _mm256_min_epi32(floor(_mm256_add_ps(gx, ex)), ints(f.grid.cols as i32 - 1));
        let (rows, cols) = (_mm256_sub_epi32(r1, r0), _mm256_sub_epi32(c1, c0));
        let limit = ints(CoverGroup::BOX_CELLS as i32 - 1);
        let big = _mm256_or_si256(
            _mm256_cmpgt_epi32(rows, limit),
            _mm256_cmpgt_epi32(cols, limit),
        );
        let in_range = _mm256_movemask_ps(in_range([gx, gy, ex, ey])) as u32;
        let big = _mm256_movemask_ps(_mm256_castsi256_ps(big)) as u32;
        out.scalar = kept & (!in_range | big);
        let lanes = kept & !out.scalar;
        let lanes = lane_mask(lanes);
        // The group's largest box among the lanes it covers (a box may be empty: fewer than one cell), by a
        // lane-wise maximum (as a scalar loop over the lanes, it was a tenth of this function).
        let largest = |size: __m256i| {
            let cells = _mm256_max_epi32(_mm256_add_epi32(size, one), ints(0));
            largest_lane(_mm256_and_si256(cells, lanes)) as usize
        };
        (out.rows, out.cols) = (largest(rows), largest(cols));
        let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
        let corner = |c: usize, (su, sv): (f32, f32)| {
            let along = |p: __m256, d: __m256, sign: f32| {
                if sign > 0.0 {
                    _mm256_add_ps(p, d)
                } else {
                    _mm256_sub_ps(p, d)
                }
            };
            along(along(p[c], du[c], su), dv[c], sv)
        };
        let grid = corners.map(|s| grid_point(f, corner(0, s), corner(1, s)));
        let quad = Quad {
            gx: grid.map(|g| g.0),
            gy: grid.map(|g| g.1),
            z: corners.map(|s| corner(2, s)),
        };
        let cells = CellsToCover {
            r0,
            c0,
            rows: _mm256_add_epi32(rows, one),
            cols: _mm256_add_epi32(cols, one),
            lanes,
            inside: _mm256_cmpgt_epi32(inside_lanes(inside, i), _mm256_setzero_si256()),
            region,
            grid_cols: f.grid.cols as i32,
        };
        let mut covered = _mm256_setzero_si256();
        for dr in 0..out.rows {
            for dc in 0..out.cols {
                let slot = dr * out.cols + dc;
                let lanes = cells.cover(&quad, (dr, dc), slot, out);
                covered = _mm256_or_si256(covered, _mm256_and_si256(lanes, ints(1 << slot)));
            }
        }
        out.covered = cast(covered);
    }

    /// [`super::observe_touched`].
    #[target_feature(enable = "avx2")]
    pub(super) fn observe_touched(
        cells: &mut crate::integrate::CellTops,
        layers: &mut MapLayers<'_>,
        rule: &ObserveRule,
    ) -> usize {
        let n = cells.top_z.len();
        let mut hits = 0;
        for word in 0..cells.touched.len() {
            let bits = std::mem::take(&mut cells.touched[word]);
            for group in 0..8 {
                let byte = (bits >> (8 * group)) as u8;
                let first = word * 64 + 8 * group;
                if byte == 0 {
                    continue;
                }
                if first + LANES > n {
                    // Left to the scalar drain.
                    cells.touched[word] |= u64::from(byte) << (8 * group);
                    continue;
                }
                hits += observe_group(cells, layers, rule, first, byte);
            }
        }
        hits
    }

    /// Cells `first..first + 8` of which `byte` has a bit: [`observe_touched`]'s update of each, by the
    /// scalar update's operations in its order, as masks. Returns the hits.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn observe_group(
        cells: &mut crate::integrate::CellTops,
        layers: &mut MapLayers<'_>,
        rule: &ObserveRule,
        first: usize,
        byte: u8,
    ) -> usize {
        let set = _mm256_set1_ps;
        let touched = _mm256_castsi256_ps(lane_mask(u32::from(byte)));
        let height = _mm256_sub_ps(load(&cells.top_z, first), set(rule.board_top_z_m));
        let hit = _mm256_cmp_ps(height, set(rule.occupied_height_m), _CMP_GT_OQ);
        // `(log_odds + step).clamp(min, max)`: below min is min, then above max is max (NaN stays).
        let log_odds = load(layers.log_odds, first);
        let step = _mm256_blendv_ps(set(rule.log_odds_miss), set(rule.log_odds_hit), hit);
        let mut updated = _mm256_add_ps(log_odds, step);
        let (min, max) = (set(rule.log_odds_min), set(rule.log_odds_max));
        updated = _mm256_blendv_ps(updated, min, _mm256_cmp_ps(updated, min, _CMP_LT_OQ));
        updated = _mm256_blendv_ps(updated, max, _mm256_cmp_ps(updated, max, _CMP_GT_OQ));
        store(
            layers.log_odds,
            first,
            _mm256_blendv_ps(log_odds, updated, touched),
        );
        let touched16 = narrow(touched);
        let observations = load_u16(layers.observations, first);
        let counted = _mm_adds_epu16(observations, _mm_set1_epi16(1));
        store_u16(
            layers.observations,
            first,
            _mm_blendv_epi8(observations, counted, touched16),
        );
        // The highest height stays unless it is none yet (NaN) or lower; the latest always replaces.
        let old = load(layers.height_m, first);
        let replace = if rule.keep_highest {
            _mm256_or_ps(
                _mm256_cmp_ps(old, old, _CMP_UNORD_Q),
                _mm256_cmp_ps(height, old, _CMP_GT_OQ),
            )
        } else {
            _mm256_castsi256_ps(_mm256_set1_epi32(-1))
        };
        let replace = _mm256_and_ps(replace, touched);
        store(
            layers.height_m,
            first,
            _mm256_blendv_ps(old, height, replace),
        );
        let labels = load_u16(layers.labels, first);
        let top_labels = load_u16(&cells.top_label, first);
        store_u16(
            layers.labels,
            first,
            _mm_blendv_epi8(labels, top_labels, narrow(replace)),
        );
        // Untouched cells hold -inf and no footprint already.
        store(&mut cells.top_z, first, set(f32::NEG_INFINITY));
        cells.by_footprint[first..first + LANES].fill(false);
        _mm256_movemask_ps(_mm256_and_ps(hit, touched)).count_ones() as usize
    }

    /// Eight `u16` from `s[at..]`.
    #[inline(always)]
    fn load_u16(s: &[u16], at: usize) -> __m128i {
        bytemuck::pod_read_unaligned(bytemuck::cast_slice(&s[at..at + LANES]))
    }

    /// Eight `u16` into `s[at..]`.
    #[inline(always)]
    fn store_u16(s: &mut [u16], at: usize, v: __m128i) {
        bytemuck::cast_slice_mut(&mut s[at..at + LANES]).copy_from_slice(bytemuck::bytes_of(&v));
    }

    /// Bit `k` of `bits` (of eight) as lane `k`'s mask: all ones where set.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn lane_mask(bits: u32) -> __m256i {
        let lane_bits = _mm256_and_si256(
            _mm256_set1_epi32(bits as i32),
            _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128),
        );
        _mm256_cmpgt_epi32(lane_bits, _mm256_setzero_si256())
    }

    /// The largest of eight lanes.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn largest_lane(v: __m256i) -> i32 {
        let v = _mm256_max_epi32(v, _mm256_permute2x128_si256::<1>(v, v));
        let v = _mm256_max_epi32(v, _mm256_shuffle_epi32::<0b01_00_11_10>(v));
        let v = _mm256_max_epi32(v, _mm256_shuffle_epi32::<0b10_11_00_01>(v));
        _mm256_cvtsi256_si32(v)
    }

    /// The boxes of a group's lanes and what decides which of their cells a footprint covers.
    struct CellsToCover {
        r0: __m256i,
        c0: __m256i,
        /// Each box's rows and columns (none or fewer for an empty box).
        rows: __m256i,
        cols: __m256i,
        /// The lanes the group covers, and their pixels' sides, as masks.
        lanes: __m256i,
        inside: __m256i,
        region: crate::CellRect,
        grid_cols: i32,
    }

    impl CellsToCover {
        /// Offset `(dr, dc)` of every lane's box into `out`'s slot `slot`: the footprint pass's test of the
        /// cell (in its box, on the pixel's side) and its height in the first triangle that holds the centre.
        /// Returns the lanes that cover their cell there, as a mask.
        #[target_feature(enable = "avx2")]
        #[inline]
        fn cover(
            &self,
            quad: &Quad,
            (dr, dc): (usize, usize),
            slot: usize,
            out: &mut CoverGroup,
        ) -> __m256i {
            let ints = _mm256_set1_epi32;
            let (dr, dc) = (dr as i32, dc as i32);
            let row = _mm256_add_epi32(self.r0, ints(dr));
            let col = _mm256_add_epi32(self.c0, ints(dc));
            let in_box = _mm256_and_si256(
                _mm256_cmpgt_epi32(self.rows, ints(dr)),
                _mm256_cmpgt_epi32(self.cols, ints(dc)),
            );
            let same_side = on_own_side(&self.region, (row, col), self.inside);
            let centre = (_mm256_cvtepi32_ps(col), _mm256_cvtepi32_ps(row));
            let (first, z_first) = height_in_triangle(quad, [0, 1, 2], centre);
            let (second, z_second) = height_in_triangle(quad, [0, 2, 3], centre);
            let z = _mm256_blendv_ps(z_second, z_first, first);
            let held = _mm256_castps_si256(_mm256_or_ps(first, second));
            let covered = _mm256_and_si256(
                _mm256_and_si256(self.lanes, in_box),
                _mm256_and_si256(same_side, held),
            );
            out.z[slot] = bytemuck::cast(z);
            out.index[slot] = cast(cell_index((row, col), self.grid_cols));
            covered
        }
    }

    /// The footprint pass's `height_in_triangle` in lanes: all-ones where triangle `t` of the quadrilateral
    /// holds the centre `c` (edges included), and the height there. The pass's early rejection (an edge
    /// function surely of the area's opposite sign) only skips weights that would be negative, so the weights'
    /// signs alone decide here, with the same quotients and sums.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn height_in_triangle(q: &Quad, t: [usize; 3], c: (__m256, __m256)) -> (__m256, __m256) {
        let (sub, mul) = (_mm256_sub_ps, _mm256_mul_ps);
        let point = |k: usize| (q.gx[t[k]], q.gy[t[k]]);
        let (a, b, d) = (point(0), point(1), point(2));
        let edge = |p: (__m256, __m256), r: (__m256, __m256), s: (__m256, __m256)| {
            sub(
                mul(sub(r.0, p.0), sub(s.1, p.1)),
                mul(sub(r.1, p.1), sub(s.0, p.0)),
            )
        };
        let area = edge(a, b, d);
        let flat = _mm256_cmp_ps(abs(area), _mm256_set1_ps(1e-9), _CMP_LT_OQ);
        let (w0, w1, w2) = (
            _mm256_div_ps(edge(b, d, c), area),
            _mm256_div_ps(edge(d, a, c), area),
            _mm256_div_ps(edge(a, b, c), area),
        );
        let zero = _mm256_setzero_ps();
        let non_negative = |w: __m256| _mm256_cmp_ps(w, zero, _CMP_GE_OQ);
        let held = _mm256_andnot_ps(
            flat,
            _mm256_and_ps(
                _mm256_and_ps(non_negative(w0), non_negative(w1)),
                non_negative(w2),
            ),
        );
        let z = _mm256_add_ps(
            _mm256_add_ps(mul(w0, q.z[t[0]]), mul(w1, q.z[t[1]])),
            mul(w2, q.z[t[2]]),
        );
        (held, z)
    }

    /// `|v|`, lane by lane.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn abs(v: __m256) -> __m256 {
        _mm256_andnot_ps(_mm256_set1_ps(-0.0), v)
    }

    /// The pixels' grid coordinates with cell centres at integers, as the footprint pass computes them.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn grid_point(f: &FootprintLanes<'_>, px: __m256, py: __m256) -> (__m256, __m256) {
        let (set, inv_cell) = (_mm256_set1_ps, _mm256_set1_ps(f.inv_cell));
        let at = |p: __m256, min: f32| {
            _mm256_sub_ps(
                _mm256_mul_ps(_mm256_sub_ps(p, set(min)), inv_cell),
                set(0.5),
            )
        };
        (at(px, f.grid.x_min_m), at(py, f.grid.y_min_m))
    }

    /// The lanes whose values all stay below 2^23, so that their sums stay below 2^24 and the lanes' integer
    /// conversion is the pass's saturating one; the others are left to the pass.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn in_range(values: [__m256; 4]) -> __m256 {
        let small = |v: __m256| _mm256_cmp_ps(abs(v), _mm256_set1_ps(8.0e6), _CMP_LT_OQ);
        let [a, b, c, d] = values;
        _mm256_and_ps(
            _mm256_and_ps(small(a), small(b)),
            _mm256_and_ps(small(c), small(d)),
        )
    }

    /// [`FootprintLanes::count_boxes`]: each half step bounded by the largest of its link cases (the central
    /// difference, half the way ahead, half the way back, each at most what a link allows, and the
    /// fronto-parallel half pixel), with `f32::max`'s rule that a NaN (a neighbour with no point) is ignored:
    /// `max_ps` returns its second operand where either is NaN, and the bound, never NaN, is always the
    /// second. And each point's own cell.
    #[target_feature(enable = "avx2")]
    pub(super) fn count_boxes(f: &FootprintLanes<'_>, i: usize) -> CountBoxes {
        let set = _mm256_set1_ps;
        let w = f.width;
        let (px, py) = (load(f.x, i), load(f.y, i));
        if no_point(px) {
            // Neither sure nor unsure: no pixel of the group has a point.
            return CountBoxes::default();
        }
        let depth = load(f.depth, i);
        let cap = set(f.max_linked_step_m);
        let bound = |before: usize, after: usize, fronto: f32, p: __m256, s: &[f32]| {
            let (b, a) = (load(s, before), load(s, after));
            let mut linked = _mm256_setzero_ps();
            for step in [
                _mm256_mul_ps(set(0.5), _mm256_sub_ps(a, p)),
                _mm256_mul_ps(set(0.25), _mm256_sub_ps(a, b)),
                _mm256_mul_ps(set(0.5), _mm256_sub_ps(p, b)),
            ] {
                linked = _mm256_max_ps(abs(step), linked);
            }
            let fronto = abs(_mm256_mul_ps(set(fronto), depth));
            _mm256_max_ps(_mm256_min_ps(linked, cap), fronto)
        };
        let bu_x = bound(i - 1, i + 1, f.half_u.x, px, f.x);
        let bu_y = bound(i - 1, i + 1, f.half_u.y, py, f.y);
        let bv_x = bound(i - w, i + w, f.half_v.x, px, f.x);
        let bv_y = bound(i - w, i + w, f.half_v.y, py, f.y);
        let inv_cell = set(f.inv_cell);
        let ex = _mm256_mul_ps(_mm256_add_ps(bu_x, bv_x), inv_cell);
        let ey = _mm256_mul_ps(_mm256_add_ps(bu_y, bv_y), inv_cell);
        let (gx, gy) = grid_point(f, px, py);
        let one = _mm256_set1_epi32(1);
        let first = |g: __m256, e: __m256| {
            cast::<[i32; LANES]>(_mm256_add_epi32(floor(_mm256_sub_ps(g, e)), one))
        };
        let last = |g: __m256, e: __m256| cast::<[i32; LANES]>(floor(_mm256_add_ps(g, e)));
        let has_point = _mm256_cmp_ps(px, px, _CMP_ORD_Q);
        let in_range = in_range([gx, gy, ex, ey]);
        let sure = _mm256_movemask_ps(_mm256_and_ps(has_point, in_range)) as u32;
        let unsure = _mm256_movemask_ps(_mm256_andnot_ps(in_range, has_point)) as u32;
        CountBoxes {
            r0: first(gy, ey),
            r1: last(gy, ey),
            c0: first(gx, ex),
            c1: last(gx, ex),
            cell: point_cells(f, px, py),
            sure,
            unsure,
        }
    }

    /// The index of each point's cell as the grid's `cell_of` finds it (the same division and truncation),
    /// or -1 where it has none (outside the grid, NaN).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn point_cells(f: &FootprintLanes<'_>, px: __m256, py: __m256) -> [i32; LANES] {
        let (in_grid, row, col) = cells_of(&f.grid, px, py);
        let index = cell_index((row, col), f.grid.cols as i32);
        cast(_mm256_blendv_epi8(_mm256_set1_epi32(-1), index, in_grid))
    }

    /// The grid index of each lane's cell: `row * cols + col`, as `GridGeometry::index` computes it.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn cell_index((row, col): (__m256i, __m256i), cols: i32) -> __m256i {
        _mm256_add_epi32(_mm256_mullo_epi32(row, _mm256_set1_epi32(cols)), col)
    }

    /// The cells of eight points as `cell_of` finds them: all-ones lanes where the point has one, and its row
    /// and column (meaningless elsewhere).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn cells_of(grid: &crate::GridGeometry, px: __m256, py: __m256) -> (__m256i, __m256i, __m256i) {
        let set = _mm256_set1_ps;
        let col = _mm256_div_ps(_mm256_sub_ps(px, set(grid.x_min_m)), set(grid.cell_size_m));
        let row = _mm256_div_ps(_mm256_sub_ps(py, set(grid.y_min_m)), set(grid.cell_size_m));
        let zero = _mm256_setzero_ps();
        // `col as usize < cols` is `col < cols` for `col >= 0`; both false for NaN.
        let (cols, rows) = (grid.cols as f32, grid.rows as f32);
        let in_grid = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps(col, zero, _CMP_GE_OQ),
                _mm256_cmp_ps(row, zero, _CMP_GE_OQ),
            ),
            _mm256_and_ps(
                _mm256_cmp_ps(col, set(cols), _CMP_LT_OQ),
                _mm256_cmp_ps(row, set(rows), _CMP_LT_OQ),
            ),
        );
        (
            _mm256_castps_si256(in_grid),
            _mm256_cvttps_epi32(row),
            _mm256_cvttps_epi32(col),
        )
    }

    /// `region.contains(row, col) == inside` as masks (`inside`: all-ones lanes for the interior's side).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn on_own_side(
        region: &crate::CellRect,
        (row, col): (__m256i, __m256i),
        inside: __m256i,
    ) -> __m256i {
        // `begin <= v < end` as `v > begin - 1 && end > v`; the region's bounds are grid rows and columns.
        let within = |v: __m256i, begin: usize, end: usize| {
            _mm256_and_si256(
                _mm256_cmpgt_epi32(v, _mm256_set1_epi32(begin as i32 - 1)),
                _mm256_cmpgt_epi32(_mm256_set1_epi32(end as i32), v),
            )
        };
        let in_region = _mm256_and_si256(
            within(row, region.row_begin, region.row_end),
            within(col, region.col_begin, region.col_end),
        );
        _mm256_cmpeq_epi32(in_region, inside)
    }

    /// [`PointCells::observed`]: `cell_of`, then `region.contains(row, col) == inside` as masks.
    #[target_feature(enable = "avx2")]
    pub(super) fn observed_cells(p: &PointCells<'_>, i: usize) -> ([i32; LANES], u32) {
        let px = load(p.x, i);
        if no_point(px) {
            return ([0; LANES], 0);
        }
        let (in_grid, row, col) = cells_of(&p.grid, px, load(p.y, i));
        let inside = _mm256_cmpgt_epi32(inside_lanes(p.inside, i), _mm256_setzero_si256());
        let same_side = on_own_side(&p.region, (row, col), inside);
        let index = cell_index((row, col), p.grid.cols as i32);
        let observed = _mm256_and_si256(in_grid, same_side);
        (
            cast(index),
            _mm256_movemask_ps(_mm256_castsi256_ps(observed)) as u32,
        )
    }

    /// [`super::row_sides`] eight columns at a time, as far as whole groups of eight go: the nudge along the ray
    /// as [`InteriorSide::inside`] computes it (glam's `normalize_or_zero`: the reciprocal of the square root
    /// of `(x x + y y) + z z`, zero where it is not finite and positive). Returns the first column not done.
    #[target_feature(enable = "avx2")]
    pub(super) fn row_sides(
        side: &InteriorSide,
        camera_origin: glam::Vec3,
        [x, y, z]: [&[f32]; 3],
        inside: &mut [bool],
    ) -> usize {
        let set = _mm256_set1_ps;
        let nudge = set(side.nudge_m);
        let (x0, x1) = (set(side.x_m[0]), set(side.x_m[1]));
        let (y0, y1) = (set(side.y_m[0]), set(side.y_m[1]));
        let near =
            |v: __m256, e: __m256| _mm256_cmp_ps(abs(_mm256_sub_ps(v, e)), nudge, _CMP_LT_OQ);
        let within = |v: __m256, e0: __m256, e1: __m256| {
            _mm256_and_ps(
                _mm256_cmp_ps(v, e0, _CMP_GE_OQ),
                _mm256_cmp_ps(v, e1, _CMP_LT_OQ),
            )
        };
        let o = camera_origin;
        let (w, mut u) = (inside.len(), 0);
        while u + LANES <= w {
            let (px, py, pz) = (load(x, u), load(y, u), load(z, u));
            let near_any = _mm256_or_ps(
                _mm256_or_ps(near(px, x0), near(px, x1)),
                _mm256_or_ps(near(py, y0), near(py, y1)),
            );
            let has_point = _mm256_cmp_ps(pz, pz, _CMP_ORD_Q);
            if _mm256_movemask_ps(near_any) == 0 {
                // No point near the boundary: the nudge moves none (the blend below keeps each point).
                let inner = _mm256_and_ps(within(px, x0, x1), within(py, y0, y1));
                put_flags(
                    &mut inside[u..u + LANES],
                    _mm256_movemask_ps(_mm256_and_ps(has_point, inner)) as u32,
                );
                u += LANES;
                continue;
            }
            let (dx, dy, dz) = (
                _mm256_sub_ps(px, set(o.x)),
                _mm256_sub_ps(py, set(o.y)),
                _mm256_sub_ps(pz, set(o.z)),
            );
            let dot = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                _mm256_mul_ps(dz, dz),
            );
            let rcp = _mm256_div_ps(set(1.0), _mm256_sqrt_ps(dot));
            let normal = _mm256_and_ps(
                _mm256_cmp_ps(abs(rcp), set(f32::INFINITY), _CMP_LT_OQ),
                _mm256_cmp_ps(rcp, _mm256_setzero_ps(), _CMP_GT_OQ),
            );
            // The unit vector's component times the nudge, added to the point: zero where not normal.
            let nudged = |p: __m256, d: __m256| {
                let unit = _mm256_and_ps(_mm256_mul_ps(d, rcp), normal);
                _mm256_blendv_ps(p, _mm256_add_ps(p, _mm256_mul_ps(unit, nudge)), near_any)
            };
            let (qx, qy) = (nudged(px, dx), nudged(py, dy));
            let inner = _mm256_and_ps(within(qx, x0, x1), within(qy, y0, y1));
            let sides = _mm256_movemask_ps(_mm256_and_ps(has_point, inner)) as u32;
            put_flags(&mut inside[u..u + LANES], sides);
            u += LANES;
        }
        u
    }

    /// A vector's lanes as an array.
    #[inline(always)]
    fn cast<T: bytemuck::Pod>(v: __m256i) -> T {
        bytemuck::cast(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Mat3;

    /// A depth row of every kind of value: valid depths near and far, NaN, infinities, zero and negatives.
    fn depths(n: usize, seed: u32) -> Vec<f32> {
        (0..n as u32)
            .map(|i| {
                let h = (i.wrapping_mul(2_654_435_761) ^ seed).wrapping_mul(40_503);
                match h % 11 {
                    0 => f32::NAN,
                    1 => f32::INFINITY,
                    2 => 0.0,
                    3 => -0.2,
                    4 => 1e-30,
                    _ => 0.2 + (h % 1000) as f32 * 7.3e-4,
                }
            })
            .collect()
    }

    #[test]
    fn points_in_lanes_are_the_points_one_at_a_time_bit_for_bit() {
        if !has_avx2() {
            return;
        }
        let rotation = Mat3::from_rotation_x(0.6) * Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z);
        let pose = Affine3A::from_mat3_translation(rotation, Vec3::new(0.03, 0.5, 1.2));
        for (w, seed) in [(37, 1), (64, 2), (320, 3)] {
            let depth = depths(w, seed);
            let ray_x: Vec<f32> = (0..w)
                .map(|u| (u as f32 - 0.4 * w as f32) * 3.1e-3)
                .collect();
            let frame = RowFrame {
                depth: &depth,
                ray_x: &ray_x,
                ray_y: -0.21,
                world_from_camera: &pose,
                z_band: [0.85, 1.2],
            };
            let run = |lanes: bool| {
                let (mut x, mut y, mut z) = (vec![0.0; w], vec![0.0; w], vec![0.0; w]);
                let mut row = PointRow {
                    x: &mut x,
                    y: &mut y,
                    z: &mut z,
                };
                let valid = frame.points(&mut row, lanes);
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                (valid, bits(&x), bits(&y), bits(&z))
            };
            let (lanes, scalar) = (run(true), run(false));
            assert_eq!(lanes, scalar, "row of {w}");
            let kept = scalar
                .3
                .iter()
                .filter(|&&b| !f32::from_bits(b).is_nan())
                .count();
            assert!(
                kept > w / 4 && kept < scalar.0,
                "row of {w}: {kept} of {} kept",
                scalar.0
            );
        }
    }

    #[test]
    fn links_in_lanes_are_the_links_one_at_a_time() {
        if !has_avx2() {
            return;
        }
        let test = SurfaceTest {
            camera_origin: Vec3::new(0.0, 0.3, 1.3),
            max_cos_to_ray: 85f32.to_radians().sin(),
            max_gap_sq: 0.05 * 0.05,
        };
        // Points along a surface with steps, jumps, NaN gaps and both sides of the boundary.
        let row_of = |w: usize, shift: f32| {
            let (mut x, mut y, mut z, mut inside) = (vec![], vec![], vec![], vec![]);
            for u in 0..w {
                let h = (u as u32).wrapping_mul(2_654_435_761) >> 7;
                let nan = h.is_multiple_of(13);
                let step = if h.is_multiple_of(5) { 0.04 } else { 0.0 };
                let jump = if h.is_multiple_of(17) { 0.3 } else { 0.0 };
                let p = Vec3::new(u as f32 * 2e-3, 0.8 + shift + jump, 0.92 + step);
                let p = if nan { Vec3::NAN } else { p };
                x.push(p.x);
                y.push(p.y);
                z.push(p.z);
                inside.push(!h.is_multiple_of(7));
            }
            (x, y, z, inside)
        };
        for w in [9, 31, 64, 321] {
            let (a, b) = (row_of(w, 0.0), row_of(w, 1.5e-3));
            let row = LinkRow {
                x: &a.0,
                y: &a.1,
                z: &a.2,
                inside: &a.3,
            };
            let next = LinkRow {
                x: &b.0,
                y: &b.1,
                z: &b.2,
                inside: &b.3,
            };
            for below in [Some(next), None] {
                let run = |lanes: bool| {
                    let (mut right, mut down) = (vec![true; w], vec![true; w]);
                    link_row(&test, row, below, (&mut right, &mut down), lanes);
                    (right, down)
                };
                let (lanes, scalar) = (run(true), run(false));
                assert_eq!(
                    lanes,
                    scalar,
                    "row of {w}, a row below: {}",
                    below.is_some()
                );
                let linked = scalar.0.iter().filter(|&&l| l).count();
                assert!(
                    linked > w / 3 && linked < w,
                    "row of {w}: {linked} linked to the right"
                );
            }
        }
    }

    /// Points of every kind around the interior's boundary and the grid's edges: on the boundary, within the
    /// nudge of it on either side, beyond the grid, NaN, and at the camera itself (a zero ray).
    fn boundary_points(grid: &crate::GridGeometry, side: &InteriorSide, origin: Vec3) -> Vec<Vec3> {
        let mut points = Vec::new();
        let xs = [
            side.x_m[0],
            side.x_m[1],
            grid.x_min_m,
            grid.x_min_m + grid.cols as f32 * grid.cell_size_m,
        ];
        let ys = [side.y_m[0], side.y_m[1], grid.y_min_m, 0.8];
        for (k, (&x, &y)) in xs.iter().zip(&ys).cycle().take(4 * 37).enumerate() {
            let h = (k as u32).wrapping_mul(2_654_435_761) >> 9;
            let offset = |h: u32| (h % 41) as f32 * 1e-5 - 2e-4;
            let p = Vec3::new(x + offset(h), y + offset(h >> 6), 0.92 + offset(h >> 12));
            points.push(match h % 9 {
                0 => Vec3::NAN,
                1 => origin,
                2 => Vec3::new(x, 0.8, 0.95),
                3 => Vec3::new(0.0, y, 0.95),
                4 | 5 => Vec3::new(offset(h) * 100.0, 0.8 + offset(h >> 6) * 100.0, 0.93),
                _ => p,
            });
        }
        points
    }

    /// The default map's grid, its interior and the interior's side test.
    fn default_sides() -> (crate::GridGeometry, crate::CellRect, InteriorSide) {
        let config = crate::MapConfig::default();
        let grid = crate::GridGeometry::from_config(&config).expect("grid");
        let region = grid.cells_with_centres_in(config.evaluation_x_m, config.evaluation_y_m);
        (grid, region, InteriorSide::new(&grid, region))
    }

    #[test]
    fn sides_in_lanes_are_the_sides_one_at_a_time() {
        if !has_avx2() {
            return;
        }
        let (grid, _, side) = default_sides();
        let origin = Vec3::new(0.01, 0.45, 1.3);
        let points = boundary_points(&grid, &side, origin);
        let (x, y, z): (Vec<f32>, Vec<f32>, Vec<f32>) = (
            points.iter().map(|p| p.x).collect(),
            points.iter().map(|p| p.y).collect(),
            points.iter().map(|p| p.z).collect(),
        );
        let run = |lanes: bool| {
            let mut inside = vec![true; points.len()];
            row_sides(&side, origin, [&x, &y, &z], &mut inside, lanes);
            inside
        };
        let (lanes, scalar) = (run(true), run(false));
        assert_eq!(lanes, scalar);
        let inside = scalar.iter().filter(|&&i| i).count();
        assert!(
            inside > points.len() / 5 && inside < points.len() * 2 / 3,
            "{inside} of {} inside",
            points.len()
        );
    }

    #[test]
    fn point_cells_in_lanes_are_cell_of_and_the_side_test() {
        if !has_avx2() {
            return;
        }
        let (grid, region, side) = default_sides();
        let points = boundary_points(&grid, &side, Vec3::new(0.0, 0.4, 1.3));
        let n = points.len() / 8 * 8;
        let (x, y): (Vec<f32>, Vec<f32>) = points.iter().map(|p| (p.x, p.y)).unzip();
        let inside: Vec<bool> = (0..points.len()).map(|i| i % 3 != 0).collect();
        let cells = PointCells {
            x: &x,
            y: &y,
            inside: &inside,
            grid,
            region,
        }
        .where_supported()
        .expect("AVX2");
        let mut observed = 0;
        for group in (0..n).step_by(8) {
            let (indices, bits) = cells.observed(group);
            for (k, &index) in indices.iter().enumerate() {
                let i = group + k;
                let scalar = grid
                    .cell_of(x[i], y[i])
                    .filter(|&(row, col)| region.contains(row, col) == inside[i])
                    .map(|(row, col)| grid.index(row, col) as i32);
                let lane = ((bits >> k) & 1 == 1).then_some(index);
                assert_eq!(lane, scalar, "point {i}: {:?}", points[i]);
                observed += usize::from(scalar.is_some());
            }
        }
        assert!(
            observed > n / 5 && observed < n * 2 / 3,
            "{observed} of {n} observed"
        );
    }
}
