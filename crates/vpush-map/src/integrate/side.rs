//! Which side of the interior's boundary a pixel is on (see the module documentation of `integrate`).

use glam::Vec3;

/// Which side of the interior's boundary a point is on (see the module documentation).
pub(super) struct InteriorSide {
    /// The boundary's x and y, metres.
    pub(super) x_m: [f32; 2],
    pub(super) y_m: [f32; 2],
    /// How far a point is moved along its ray to decide its side: a tenth of a cell.
    pub(super) nudge_m: f32,
}

impl InteriorSide {
    pub(super) fn new(grid: &crate::GridGeometry, region: crate::CellRect) -> Self {
        let c = grid.cell_size_m;
        Self {
            x_m: [
                grid.x_min_m + region.col_begin as f32 * c,
                grid.x_min_m + region.col_end as f32 * c,
            ],
            y_m: [
                grid.y_min_m + region.row_begin as f32 * c,
                grid.y_min_m + region.row_end as f32 * c,
            ],
            nudge_m: 0.1 * c,
        }
    }

    /// Whether a pixel's point is on the interior's side: false where the pixel has none (NaN), else
    /// [`Self::inside`].
    #[inline]
    pub(super) fn of_point(&self, p: Vec3, camera_origin: Vec3) -> bool {
        !p.z.is_nan() && self.inside(p, camera_origin)
    }

    /// Only points within the nudge of the boundary can change side, so only those pay for the ray; the
    /// side is then a comparison with the boundary's coordinates (no division). At the boundary itself it may
    /// round differently from the point's cell, and such a point then observes nothing, which is harmless.
    #[inline]
    pub(super) fn inside(&self, p: Vec3, camera_origin: Vec3) -> bool {
        let within = |v: f32, edges: [f32; 2]| v >= edges[0] && v < edges[1];
        let near = |v: f32, edges: [f32; 2]| {
            (v - edges[0]).abs() < self.nudge_m || (v - edges[1]).abs() < self.nudge_m
        };
        let q = if near(p.x, self.x_m) || near(p.y, self.y_m) {
            p + (p - camera_origin).normalize_or_zero() * self.nudge_m
        } else {
            p
        };
        within(q.x, self.x_m) && within(q.y, self.y_m)
    }
}
