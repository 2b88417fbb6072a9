//! Pixel footprints: the patch of surface each valid pixel stands for, and the cells whose centres it covers.

use glam::Vec3;

use super::lanes::{CoverGroup, FootprintLanes};
use super::reveal::CellSums;
use crate::LABEL_NONE;

/// Decides whether two neighbouring depth points lie on one surface or straddle a depth jump (an occlusion
/// edge): across a jump the segment between them runs almost along the view ray.
#[derive(Clone, Copy)]
pub(super) struct SurfaceTest {
    pub(super) camera_origin: Vec3,
    /// sin(max_incidence): a segment closer than 90 deg - max_incidence to the ray is a jump.
    pub(super) max_cos_to_ray: f32,
    pub(super) max_gap_sq: f32,
}

impl SurfaceTest {
    #[inline(always)]
    pub(super) fn linked(&self, a: Vec3, b: Vec3) -> bool {
        let gap = b - a;
        let gap_sq = gap.length_squared();
        if a.x.is_nan() || b.x.is_nan() || gap_sq > self.max_gap_sq {
            return false;
        }
        let ray = 0.5 * (a + b) - self.camera_origin;
        let along = gap.dot(ray);
        along * along <= self.max_cos_to_ray * self.max_cos_to_ray * gap_sq * ray.length_squared()
    }
}

/// Rows per parallel task when covering footprints.
pub(super) const FOOTPRINT_BAND_ROWS: usize = 16;

/// A cell covered by a footprint, at a height, with the pixel's label.
#[derive(Clone, Copy, Debug)]
pub(super) struct CellTouch {
    pub(super) index: u32,
    pub(super) z: f32,
    pub(super) label: u16,
}

/// A frame's world points by coordinate (NaN where a pixel has none), read as vectors where a footprint needs
/// them: the frame keeps one copy of its points, not a second array of vectors.
#[derive(Clone, Copy)]
pub(super) struct PointsByCoordinate<'a> {
    pub(super) x: &'a [f32],
    pub(super) y: &'a [f32],
    pub(super) z: &'a [f32],
}

impl PointsByCoordinate<'_> {
    /// Pixel `i`'s point.
    #[inline(always)]
    pub(super) fn at(&self, i: usize) -> Vec3 {
        Vec3::new(self.x[i], self.y[i], self.z[i])
    }
}

/// Whether two neighbouring pixels lie on one surface: the tables of a linked frame, or the test itself where
/// only some pixels are covered ([`LinkTest`]).
pub(super) trait PixelLinks {
    /// Pixel `i` (in column `u`) and its right neighbour.
    fn right(&self, i: usize, u: usize) -> bool;
    /// Pixel `i` (in row `v`) and the pixel below it.
    fn down(&self, i: usize, v: usize) -> bool;
}

/// The links of every pixel, computed in one pass before the footprints (`link_pixels`).
pub(super) struct LinkTables<'a> {
    pub(super) right: &'a [bool],
    pub(super) down: &'a [bool],
}

impl PixelLinks for LinkTables<'_> {
    #[inline(always)]
    fn right(&self, i: usize, _u: usize) -> bool {
        self.right[i]
    }
    #[inline(always)]
    fn down(&self, i: usize, _v: usize) -> bool {
        self.down[i]
    }
}

/// The links tested where a footprint asks for them: for frames of which most pixels are dropped before they
/// are covered (`RevealCounter`), whose links would mostly go unread. The same test as the tables'.
pub(super) struct LinkTest<'a> {
    pub(super) test: SurfaceTest,
    pub(super) points: PointsByCoordinate<'a>,
    pub(super) inside: &'a [bool],
    pub(super) width: usize,
    pub(super) height: usize,
}

impl LinkTest<'_> {
    /// Whether pixels `i` and `j` lie on one surface: on one side of the interior's boundary, and linked.
    #[inline(always)]
    pub(super) fn linked(&self, i: usize, j: usize) -> bool {
        self.inside[i] == self.inside[j] && self.test.linked(self.points.at(i), self.points.at(j))
    }
}

impl PixelLinks for LinkTest<'_> {
    #[inline(always)]
    fn right(&self, i: usize, u: usize) -> bool {
        u + 1 < self.width && self.linked(i, i + 1)
    }
    #[inline(always)]
    fn down(&self, i: usize, v: usize) -> bool {
        v + 1 < self.height && self.linked(i, i + self.width)
    }
}

/// What computing a pixel's footprint needs to see.
pub(super) struct Footprints<'a, L> {
    pub(super) grid: crate::GridGeometry,
    pub(super) region: crate::CellRect,
    pub(super) inside: &'a [bool],
    pub(super) points: PointsByCoordinate<'a>,
    pub(super) depth: &'a [f32],
    pub(super) links: L,
    pub(super) labels: Option<&'a [u16]>,
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) half_u: Vec3,
    pub(super) half_v: Vec3,
    /// Where only some cells are wanted: the table of those cells, and a pixel whose footprint cannot reach
    /// one is dropped before its links are asked for.
    pub(super) reach: Option<&'a CellSums>,
    /// Where the CPU runs them: the lanes that drop, eight pixels at a time, the pixels whose footprint holds
    /// no cell centre (by the link tables). A count finds its pixels itself (`reveal`) and has none.
    pub(super) lanes: Option<FootprintLanes<'a>>,
}

impl<L: PixelLinks> Footprints<'_, L> {
    /// The cells under the footprints of band `band` of [`FOOTPRINT_BAND_ROWS`] image rows, pixel by pixel.
    /// Only cells that `wanted` accepts are tested and touched.
    pub(super) fn cover_band(
        &self,
        band: usize,
        wanted: &impl Fn(u32) -> bool,
        mut sink: impl FnMut(CellTouch),
    ) {
        let rows = band * FOOTPRINT_BAND_ROWS..((band + 1) * FOOTPRINT_BAND_ROWS).min(self.height);
        let n = FootprintLanes::LANES;
        let mut group = CoverGroup::new();
        for v in rows {
            let mut u = 0;
            // The lanes need a neighbour on every side: not on the first and last rows and columns. Pixels are
            // covered in the order of the columns all the same, each footprint's cells in the pass's order, so
            // the touches come in the same order. The lanes cover the footprints whose box they hold, and the
            // pass the others.
            if let Some(lanes) = self.lanes.as_ref().filter(|_| v > 0 && v + 1 < self.height) {
                self.cover(0, v, false, wanted, &mut sink);
                u = 1;
                while u + n < self.width {
                    let i = v * self.width + u;
                    let mut kept = lanes.cover_kept(i, (self.inside, self.region), &mut group);
                    while kept != 0 {
                        let k = kept.trailing_zeros() as usize;
                        kept &= kept - 1;
                        if (group.scalar >> k) & 1 == 1 {
                            self.cover(u + k, v, false, wanted, &mut sink);
                        } else {
                            self.touch_covered(&group, k, i + k, wanted, &mut sink);
                        }
                    }
                    u += n;
                }
            }
            for u in u..self.width {
                self.cover(u, v, false, wanted, &mut sink);
            }
        }
    }

    /// The touches the lanes found for lane `lane` of `group`, pixel `i`, in its box's order.
    #[inline]
    fn touch_covered(
        &self,
        group: &CoverGroup,
        lane: usize,
        i: usize,
        wanted: &impl Fn(u32) -> bool,
        sink: &mut impl FnMut(CellTouch),
    ) {
        let label = self.labels.map_or(LABEL_NONE, |l| l[i]);
        let mut slots = group.covered[lane];
        while slots != 0 {
            let slot = slots.trailing_zeros() as usize;
            slots &= slots - 1;
            let index = group.index[slot][lane] as u32;
            if wanted(index) {
                sink(CellTouch {
                    index,
                    z: group.z[slot][lane],
                    label,
                });
            }
        }
    }

    /// The cells whose centres lie under the footprint of pixel (`u`, `v`). The pixel comes as its column and
    /// row, not its index, so that no pixel pays two integer divisions to find them again. `reached`: the
    /// caller has already found that its footprint may reach a wanted cell, so the reach test is not run again.
    // Inlined at both of `cover_band`'s calls: out of line, the call cost a tenth of integration.
    #[inline(always)]
    pub(super) fn cover(
        &self,
        u: usize,
        v: usize,
        reached: bool,
        wanted: &impl Fn(u32) -> bool,
        sink: &mut impl FnMut(CellTouch),
    ) {
        let (w, pts) = (self.width, self.points);
        let i = v * w + u;
        let p = pts.at(i);
        if p.x.is_nan() {
            return;
        }
        // Half the way to each linked neighbour (a central difference when both sides are linked).
        let half_step = |back: bool, ahead: bool, before: usize, after: usize, fronto: Vec3| match (
            back, ahead,
        ) {
            (true, true) => 0.25 * (pts.at(after) - pts.at(before)),
            (false, true) => 0.5 * (pts.at(after) - p),
            (true, false) => 0.5 * (p - pts.at(before)),
            (false, false) => fronto * self.depth[i],
        };
        let g = &self.grid;
        let inv_cell = 1.0 / g.cell_size_m;
        // Grid coordinates with cell centres at integers.
        let (gx, gy) = (
            (p.x - g.x_min_m) * inv_cell - 0.5,
            (p.y - g.y_min_m) * inv_cell - 0.5,
        );
        if let Some(reach) = self.reach.filter(|_| !reached) {
            if !self.may_reach(reach, u, v, (gx, gy), inv_cell) {
                return;
            }
        }
        let left = u > 0 && self.links.right(i - 1, u - 1);
        let up = v > 0 && self.links.down(i - w, v - 1);
        let du = half_step(
            left,
            self.links.right(i, u),
            i.saturating_sub(1),
            i + 1,
            self.half_u,
        );
        let dv = half_step(
            up,
            self.links.down(i, v),
            i.saturating_sub(w),
            i + w,
            self.half_v,
        );
        let ex = (du.x.abs() + dv.x.abs()) * inv_cell;
        let ey = (du.y.abs() + dv.y.abs()) * inv_cell;
        // Most footprints hold no cell centre at all: rejected here, before any per-cell work.
        let (c1, r1) = (floor_i32(gx + ex), floor_i32(gy + ey));
        if (c1 as f32) < gx - ex || (r1 as f32) < gy - ey {
            return;
        }
        let (c0, r0) = (floor_i32(gx - ex) + 1, floor_i32(gy - ey) + 1);
        let (c0, r0) = (c0.max(0), r0.max(0));
        let (c1, r1) = (c1.min(g.cols as i32 - 1), r1.min(g.rows as i32 - 1));
        let quad = [p - du - dv, p + du - dv, p + du + dv, p - du + dv];
        let gc = quad.map(|q| {
            (
                (q.x - g.x_min_m) * inv_cell - 0.5,
                (q.y - g.y_min_m) * inv_cell - 0.5,
            )
        });
        let label = self.labels.map_or(LABEL_NONE, |l| l[i]);
        let inside = self.inside[i];
        for row in r0..=r1 {
            for col in c0..=c1 {
                let index = g.index(row as usize, col as usize) as u32;
                if self.region.contains(row as usize, col as usize) != inside || !wanted(index) {
                    continue;
                }
                let c = (col as f32, row as f32);
                let z = height_in_triangle(&gc, &quad, [0, 1, 2], c)
                    .or_else(|| height_in_triangle(&gc, &quad, [0, 2, 3], c));
                if let Some(z) = z {
                    sink(CellTouch { index, z, label });
                }
            }
        }
    }

    /// Whether the footprint of pixel (`u`, `v`), at grid point `(gx, gy)`, may hold a cell of `reach`,
    /// whatever its links: its half steps are bounded by the largest each could be (each computed as
    /// [`Self::cover`] computes it, so by the rounding's monotony the bound holds to the bit), and a footprint
    /// covers only cells inside its bounding box.
    #[inline]
    fn may_reach(
        &self,
        reach: &CellSums,
        u: usize,
        v: usize,
        g: (f32, f32),
        inv_cell: f32,
    ) -> bool {
        let (w, pts) = (self.width, self.points);
        let i = v * w + u;
        let p = pts.at(i);
        // The largest |x| and |y| any of the half steps along one image axis could have. A neighbour with no
        // point (NaN) is never linked, and `f32::max` ignores its NaN (glam's `max` would not).
        let bound = |before: Option<usize>, after: Option<usize>, fronto: Vec3| {
            let widest = |b: (f32, f32), step: Vec3| (b.0.max(step.x.abs()), b.1.max(step.y.abs()));
            let f = fronto * self.depth[i];
            let mut b = (f.x.abs(), f.y.abs());
            if let Some(a) = after {
                b = widest(b, 0.5 * (pts.at(a) - p));
                if let Some(f) = before {
                    b = widest(b, 0.25 * (pts.at(a) - pts.at(f)));
                }
            }
            if let Some(f) = before {
                b = widest(b, 0.5 * (p - pts.at(f)));
            }
            b
        };
        let bu = bound(
            (u > 0).then(|| i - 1),
            (u + 1 < w).then_some(i + 1),
            self.half_u,
        );
        let bv = bound(
            (v > 0).then(|| i - w),
            (v + 1 < self.height).then_some(i + w),
            self.half_v,
        );
        let ex = (bu.0 + bv.0) * inv_cell;
        let ey = (bu.1 + bv.1) * inv_cell;
        let (gx, gy) = g;
        reach.any_in(
            floor_i32(gy - ey) + 1,
            floor_i32(gy + ey),
            floor_i32(gx - ex) + 1,
            floor_i32(gx + ex),
        )
    }
}

/// `x.floor()` as an integer, without the libm call that `f32::floor` becomes on baseline x86-64 (it was a
/// sixth of integration time). Saturates outside the `i32` range, where the grid never is.
#[inline]
fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    if (t as f32) > x {
        t - 1
    } else {
        t
    }
}

/// The height of triangle `t` of a quadrilateral at grid point `c`, if `c` lies inside it (edges included).
///
/// Most cells of a footprint's bounding box lie outside one of its triangles, so the signs of the edge
/// functions reject them before the three divisions; the weights of the cells inside are the same quotients
/// as ever, so the heights are unchanged to the bit.
#[inline]
fn height_in_triangle(
    gc: &[(f32, f32); 4],
    q: &[Vec3; 4],
    t: [usize; 3],
    c: (f32, f32),
) -> Option<f32> {
    let (a, b, d) = (gc[t[0]], gc[t[1]], gc[t[2]]);
    let edge = |p: (f32, f32), r: (f32, f32), s: (f32, f32)| {
        (r.0 - p.0) * (s.1 - p.1) - (r.1 - p.1) * (s.0 - p.0)
    };
    let area = edge(a, b, d);
    if area.abs() < 1e-9 {
        return None;
    }
    let (e0, e1, e2) = (edge(b, d, c), edge(d, a, c), edge(a, b, c));
    // An edge function of the opposite sign to the area, and too large for its quotient to underflow to -0,
    // is a negative weight for certain.
    let surely_outside = |e: f32| e * area < 0.0 && e.abs() > 1e-30 * area.abs();
    if surely_outside(e0) || surely_outside(e1) || surely_outside(e2) {
        return None;
    }
    let (w0, w1, w2) = (e0 / area, e1 / area, e2 / area);
    (w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0).then(|| w0 * q[t[0]].z + w1 * q[t[1]].z + w2 * q[t[2]].z)
}
