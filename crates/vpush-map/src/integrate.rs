//! Integration of one depth frame into the map.
//!
//! Each valid pixel is a world point and a small patch of surface: its footprint, the quadrilateral spanned by
//! half the distance to its neighbours on the same surface (or, at an occlusion edge or the image border, half
//! a pixel's spread at its own depth). A frame observes every cell that holds a point or whose centre lies under
//! a footprint, once, at the highest height it measured there: more than `occupied_height_m` above the board is
//! a hit (an object), lower is a miss (the board).
//!
//! The footprints make the observed set independent of the image resolution. With points alone, grazing views
//! of the far board leave holes between rows of points whose size grows as the image shrinks (the reference
//! code's map has them; at 320 x 240 it loses half its coverage), and a fill from pixel centre to pixel centre
//! still loses a half-pixel band along every occlusion edge.
//!
//! The board's interior (the evaluation region) is bounded by walls whose faces lie on its edges. A point on
//! a wall's face lies on the boundary of the interior's first column, so rounding alone would put it inside,
//! and a footprint linked across the crease between board and wall would carry the wall's height onto the
//! board. So every pixel has a side: inside the interior or not, decided for its point moved a tenth of a
//! cell further along its ray (a surface seen from inside the interior at its very edge is the wall behind
//! the edge). A pixel observes only cells on its own side, and two pixels on different sides are never one
//! surface. The walls stay out of the interior's border.
//!
//! Nothing here knows about the simulator: a real camera's frame, intrinsics and `world_from_camera` go through
//! the same code.

use glam::{Affine3A, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{DepthImage, MapError, OccupancyHeightMap, PinholeIntrinsics, LABEL_NONE};

/// Per-frame working memory, kept in the map so that integration allocates nothing after the first frame.
#[derive(Clone, Debug, Default)]
pub(crate) struct FrameScratch {
    /// Highest world z seen in each cell during this frame; `-inf` where untouched.
    top_z: Vec<f32>,
    /// Label of that highest point.
    top_label: Vec<u16>,
    /// Cells touched during this frame, in first-touch order.
    touched: Vec<u32>,
    /// World point of each pixel; NaN where the pixel is invalid or outside the z band.
    points: Vec<Vec3>,
    /// Whether pixel `i`'s point is on the interior's side of the evaluation region's boundary.
    inside: Vec<bool>,
    /// Whether pixel `i` and its right neighbour lie on one surface.
    linked_right: Vec<bool>,
    /// Whether pixel `i` and the pixel below it lie on one surface.
    linked_down: Vec<bool>,
}

impl FrameScratch {
    pub(crate) fn new(cells: usize) -> Self {
        Self {
            top_z: vec![f32::NEG_INFINITY; cells],
            top_label: vec![LABEL_NONE; cells],
            ..Self::default()
        }
    }

    /// Applies touches: the two halves of the grid in parallel, each scanning every list in order.
    fn apply_touches(&mut self, lists: &[&[CellTouch]]) {
        let mid = self.top_z.len() / 2;
        let (z_lo, z_hi) = self.top_z.split_at_mut(mid);
        let (l_lo, l_hi) = self.top_label.split_at_mut(mid);
        let apply = |top_z: &mut [f32], top_label: &mut [u16], begin: usize| {
            let end = begin + top_z.len();
            let mut touched = Vec::new();
            for touch in lists.iter().flat_map(|l| l.iter()) {
                let index = touch.index as usize;
                if index < begin || index >= end {
                    continue;
                }
                let top = &mut top_z[index - begin];
                if *top == f32::NEG_INFINITY {
                    touched.push(touch.index);
                }
                if touch.z > *top {
                    *top = touch.z;
                    top_label[index - begin] = touch.label;
                }
            }
            touched
        };
        let (a, b) = rayon::join(|| apply(z_lo, l_lo, 0), || apply(z_hi, l_hi, mid));
        self.touched.clear();
        self.touched.extend(a);
        self.touched.extend(b);
    }
}

/// What one frame did to the map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameIntegration {
    /// Pixels with a valid depth.
    pub valid_pixels: usize,
    /// Pixels skipped: no hit, NaN, infinite or non-positive depth.
    pub invalid_pixels: usize,
    /// Valid points that fell inside the grid and its z band.
    pub points_in_map: usize,
    /// Cells observed by this frame (each updated once).
    pub observed_cells: usize,
    /// Of those, cells updated as hits.
    pub hit_cells: usize,
}

/// Decides whether two neighbouring depth points lie on one surface or straddle a depth jump (an occlusion
/// edge): across a jump the segment between them runs almost along the view ray.
struct SurfaceTest {
    camera_origin: Vec3,
    /// sin(max_incidence): a segment closer than 90 deg - max_incidence to the ray is a jump.
    max_cos_to_ray: f32,
    max_gap_sq: f32,
}

impl SurfaceTest {
    #[inline]
    fn linked(&self, a: Vec3, b: Vec3) -> bool {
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

impl OccupancyHeightMap {
    /// Integrates one depth frame taken from `world_from_camera` (optical frame: x right, y down, z forward).
    ///
    /// Invalid pixels (NaN, infinite, zero or negative depth) are skipped. A frame that sees nothing of the map
    /// (a camera looking away from the shelf) changes nothing and reports zero observed cells.
    pub fn integrate(
        &mut self,
        image: &DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
    ) -> Result<FrameIntegration, MapError> {
        intrinsics.validate()?;
        if image.width() != intrinsics.width || image.height() != intrinsics.height {
            return Err(MapError::InvalidDepthImage(format!(
                "the image is {} x {} but the intrinsics are for {} x {}",
                image.width(),
                image.height(),
                intrinsics.width,
                intrinsics.height
            )));
        }
        if !world_from_camera.is_finite() {
            return Err(MapError::InvalidPose(
                "world_from_camera has non-finite entries".into(),
            ));
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let stats = self.integrate_with(&mut scratch, image, intrinsics, world_from_camera);
        self.scratch = scratch;
        Ok(stats)
    }

    fn integrate_with(
        &mut self,
        scratch: &mut FrameScratch,
        image: &DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
    ) -> FrameIntegration {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let depth = image.depth_m();
        let labels = image.labels();
        let label_of = |i: usize| labels.map_or(LABEL_NONE, |l| l[i]);
        let [z_lo, z_hi] = self.config.z_range_m;
        let mut stats = FrameIntegration::default();

        // 1. World points, row by row in parallel; NaN where invalid or outside the z band. And each point's
        //    side of the interior's boundary (see the module documentation).
        let grid = self.grid;
        let region = self.evaluation_region();
        let camera_origin: Vec3 = world_from_camera.translation.into();
        let side = InteriorSide::new(&grid, region);
        scratch.points.resize(w * h, Vec3::NAN);
        scratch.inside.resize(w * h, false);
        scratch
            .points
            .par_chunks_mut(w)
            .zip(scratch.inside.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, (row, inside))| {
                for (u, point) in row.iter_mut().enumerate() {
                    let d = depth[v * w + u];
                    *point = Vec3::NAN;
                    inside[u] = false;
                    if DepthImage::is_valid_depth(d) {
                        let p = world_from_camera
                            .transform_point3(intrinsics.ray_through_pixel(u as u32, v as u32) * d);
                        if p.z >= z_lo && p.z <= z_hi {
                            *point = p;
                            inside[u] = side.inside(p, camera_origin);
                        }
                    }
                }
            });
        stats.valid_pixels = depth
            .iter()
            .filter(|d| DepthImage::is_valid_depth(**d))
            .count();
        stats.invalid_pixels = w * h - stats.valid_pixels;

        // 2. Each point touches the cell it falls in (this is what marks vertical faces, whose footprints have
        //    no area seen from above); collected per band of rows in parallel, applied in step 4.
        let inside = &scratch.inside;
        let point_bands: Vec<Vec<CellTouch>> = scratch
            .points
            .par_chunks(FOOTPRINT_BAND_ROWS * w)
            .enumerate()
            .map(|(band, chunk)| {
                let first = band * FOOTPRINT_BAND_ROWS * w;
                let mut out = Vec::with_capacity(chunk.len());
                for (k, p) in chunk.iter().enumerate() {
                    let Some((row, col)) = grid.cell_of(p.x, p.y) else {
                        continue;
                    };
                    if region.contains(row, col) == inside[first + k] {
                        out.push(CellTouch {
                            index: grid.index(row, col) as u32,
                            z: p.z,
                            label: label_of(first + k),
                        });
                    }
                }
                out
            })
            .collect();
        stats.points_in_map = point_bands.iter().map(Vec::len).sum();
        let mut footprint_bands: Vec<Vec<CellTouch>> = Vec::new();

        // 3. Pixel footprints, in parallel bands of rows; the cells they cover are merged afterwards.
        if self.config.surface_fill {
            let test = SurfaceTest {
                camera_origin: world_from_camera.translation.into(),
                max_cos_to_ray: self.config.max_incidence_deg.to_radians().sin(),
                max_gap_sq: self.config.max_neighbour_gap_m * self.config.max_neighbour_gap_m,
            };
            let points = &scratch.points;
            let inside = &scratch.inside;
            let linked =
                |i: usize, j: usize| inside[i] == inside[j] && test.linked(points[i], points[j]);
            scratch.linked_right.resize(w * h, false);
            scratch.linked_down.resize(w * h, false);
            scratch
                .linked_right
                .par_chunks_mut(w)
                .zip(scratch.linked_down.par_chunks_mut(w))
                .enumerate()
                .for_each(|(v, (right, down))| {
                    for u in 0..w {
                        let i = v * w + u;
                        right[u] = u + 1 < w && linked(i, i + 1);
                        down[u] = v + 1 < h && linked(i, i + w);
                    }
                });
            let footprints = Footprints {
                grid: self.grid,
                region,
                inside,
                points,
                depth,
                linked_right: &scratch.linked_right,
                linked_down: &scratch.linked_down,
                labels,
                width: w,
                // Half a pixel at the pixel's own depth, for sides with no neighbour on the same surface.
                half_u: world_from_camera.transform_vector3(Vec3::new(
                    0.5 / intrinsics.fx,
                    0.0,
                    0.0,
                )),
                half_v: world_from_camera.transform_vector3(Vec3::new(
                    0.0,
                    0.5 / intrinsics.fy,
                    0.0,
                )),
            };
            footprint_bands = (0..h.div_ceil(FOOTPRINT_BAND_ROWS))
                .into_par_iter()
                .map(|band| {
                    let rows =
                        band * FOOTPRINT_BAND_ROWS..((band + 1) * FOOTPRINT_BAND_ROWS).min(h);
                    let mut out = Vec::new();
                    for v in rows {
                        for u in 0..w {
                            footprints.cover(v * w + u, &mut out);
                        }
                    }
                    out
                })
                .collect();
        }
        // Every touch of this frame, in a fixed order (points, then footprints, band by band): the highest z of a
        // cell wins, the first on a tie, whichever thread applies it.
        let lists: Vec<&[CellTouch]> = point_bands
            .iter()
            .chain(&footprint_bands)
            .map(Vec::as_slice)
            .collect();
        scratch.apply_touches(&lists);

        // 4. One update per observed cell.
        let board = self.config.board_top_z_m;
        let touched = std::mem::take(&mut scratch.touched);
        for &index in &touched {
            let index = index as usize;
            let top_height = scratch.top_z[index] - board;
            if top_height > self.config.occupied_height_m {
                stats.hit_cells += 1;
            }
            self.observe_cell(index, top_height, scratch.top_label[index]);
            scratch.top_z[index] = f32::NEG_INFINITY;
        }
        stats.observed_cells = touched.len();
        scratch.touched = touched;
        scratch.touched.clear();
        stats
    }
}

/// Which side of the interior's boundary a point is on (see the module documentation).
struct InteriorSide {
    /// The boundary's x and y, metres.
    x_m: [f32; 2],
    y_m: [f32; 2],
    /// How far a point is moved along its ray to decide its side: a tenth of a cell.
    nudge_m: f32,
}

impl InteriorSide {
    fn new(grid: &crate::GridGeometry, region: crate::CellRect) -> Self {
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

    /// Only points within the nudge of the boundary can change side, so only those pay for the ray; the
    /// side is then a comparison with the boundary's coordinates (no division). At the boundary itself it may
    /// round differently from the point's cell, and such a point then observes nothing, which is harmless.
    #[inline]
    fn inside(&self, p: Vec3, camera_origin: Vec3) -> bool {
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

/// Rows per parallel task when covering footprints.
const FOOTPRINT_BAND_ROWS: usize = 16;

/// A cell covered by a footprint, at a height, with the pixel's label.
struct CellTouch {
    index: u32,
    z: f32,
    label: u16,
}

/// What computing a pixel's footprint needs to see.
struct Footprints<'a> {
    grid: crate::GridGeometry,
    region: crate::CellRect,
    inside: &'a [bool],
    points: &'a [Vec3],
    depth: &'a [f32],
    linked_right: &'a [bool],
    linked_down: &'a [bool],
    labels: Option<&'a [u16]>,
    width: usize,
    half_u: Vec3,
    half_v: Vec3,
}

impl Footprints<'_> {
    /// Appends the cells whose centres lie under pixel `i`'s footprint.
    #[inline]
    fn cover(&self, i: usize, out: &mut Vec<CellTouch>) {
        let p = self.points[i];
        if p.x.is_nan() {
            return;
        }
        let (w, pts) = (self.width, self.points);
        let (u, v) = (i % w, i / w);
        // Half the way to each linked neighbour (a central difference when both sides are linked).
        let half_step = |back: bool, ahead: bool, before: usize, after: usize, fronto: Vec3| match (
            back, ahead,
        ) {
            (true, true) => 0.25 * (pts[after] - pts[before]),
            (false, true) => 0.5 * (pts[after] - p),
            (true, false) => 0.5 * (p - pts[before]),
            (false, false) => fronto * self.depth[i],
        };
        let left = u > 0 && self.linked_right[i - 1];
        let up = v > 0 && self.linked_down[i - w];
        let du = half_step(
            left,
            self.linked_right[i],
            i.saturating_sub(1),
            i + 1,
            self.half_u,
        );
        let dv = half_step(
            up,
            self.linked_down[i],
            i.saturating_sub(w),
            i + w,
            self.half_v,
        );
        let g = &self.grid;
        let inv_cell = 1.0 / g.cell_size_m;
        // Grid coordinates with cell centres at integers.
        let (gx, gy) = (
            (p.x - g.x_min_m) * inv_cell - 0.5,
            (p.y - g.y_min_m) * inv_cell - 0.5,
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
                if self.region.contains(row as usize, col as usize) != inside {
                    continue;
                }
                let c = (col as f32, row as f32);
                let z = height_in_triangle(&gc, &quad, [0, 1, 2], c)
                    .or_else(|| height_in_triangle(&gc, &quad, [0, 2, 3], c));
                if let Some(z) = z {
                    out.push(CellTouch {
                        index: g.index(row as usize, col as usize) as u32,
                        z,
                        label,
                    });
                }
            }
        }
    }
}

/// `x.floor()` as an integer, without the libm call that `f32::floor` becomes on baseline x86-64 (it was a
/// sixth of integration time). Saturates outside the `i32` range, where the grid never is.
#[inline]
pub(crate) fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    if (t as f32) > x {
        t - 1
    } else {
        t
    }
}

/// The height of triangle `t` of a quadrilateral at grid point `c`, if `c` lies inside it (edges included).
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
    let (w0, w1, w2) = (
        edge(b, d, c) / area,
        edge(d, a, c) / area,
        edge(a, b, c) / area,
    );
    (w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0).then(|| w0 * q[t[0]].z + w1 * q[t[1]].z + w2 * q[t[2]].z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CellState, MapConfig};
    use glam::Mat3;

    /// A camera 0.4 m above the board looking straight down, image x along world +x.
    fn looking_down(height_m: f32) -> Affine3A {
        // Optical z = world -z, optical x = world +x, optical y = world -y.
        let rotation = Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z);
        Affine3A::from_mat3_translation(rotation, Vec3::new(0.0, 0.9, 0.915 + height_m))
    }

    fn flat_board(k: &PinholeIntrinsics, height_m: f32) -> DepthImage {
        DepthImage::new(k.width, k.height, vec![height_m; k.pixel_count()], None)
            .expect("sizes match")
    }

    #[test]
    fn a_board_seen_from_above_is_observed_and_not_occupied() {
        let k = PinholeIntrinsics::from_vertical_fov(160, 120, 58f32.to_radians()).expect("valid");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        let stats = map
            .integrate(&flat_board(&k, 0.4), &k, &looking_down(0.4))
            .expect("integrates");
        assert_eq!(stats.invalid_pixels, 0);
        assert!(stats.observed_cells > 10_000);
        assert_eq!(stats.hit_cells, 0);
        let counts = map.state_counts();
        assert_eq!(counts.occupied, 0);
        assert!(counts.uncertain > 10_000);
    }

    #[test]
    fn nan_and_infinite_pixels_are_skipped_not_integrated() {
        let k = PinholeIntrinsics::from_vertical_fov(160, 120, 58f32.to_radians()).expect("valid");
        let mut image = flat_board(&k, 0.4);
        let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1.0, 0.0];
        for (i, d) in image.depth_m_mut().iter_mut().enumerate() {
            if i % 3 == 0 {
                *d = bad[i % bad.len()];
            }
        }
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        let stats = map
            .integrate(&image, &k, &looking_down(0.4))
            .expect("integrates");
        assert_eq!(stats.invalid_pixels, k.pixel_count().div_ceil(3));
        assert!(map.log_odds().iter().all(|l| l.is_finite()));
        assert!(map.height_m().iter().all(|h| h.is_nan() || h.abs() < 1e-3));
    }

    #[test]
    fn a_frame_of_invalid_pixels_changes_nothing() {
        let k = PinholeIntrinsics::from_vertical_fov(64, 48, 1.0).expect("valid");
        let image = DepthImage::new(64, 48, vec![0.0; 64 * 48], None).expect("sizes");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        let stats = map
            .integrate(&image, &k, &looking_down(0.4))
            .expect("integrates");
        assert_eq!(stats.observed_cells, 0);
        assert_eq!(map.entropy(), 1.0);
    }

    #[test]
    fn mismatched_sizes_and_bad_poses_are_errors() {
        let k = PinholeIntrinsics::from_vertical_fov(64, 48, 1.0).expect("valid");
        let image = DepthImage::new(32, 24, vec![0.5; 32 * 24], None).expect("sizes");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        assert!(matches!(
            map.integrate(&image, &k, &looking_down(0.4)),
            Err(MapError::InvalidDepthImage(_))
        ));
        let image = DepthImage::new(64, 48, vec![0.5; 64 * 48], None).expect("sizes");
        let mut pose = looking_down(0.4);
        pose.translation.x = f32::NAN;
        assert!(matches!(
            map.integrate(&image, &k, &pose),
            Err(MapError::InvalidPose(_))
        ));
        assert!(DepthImage::new(64, 48, vec![0.5; 10], None).is_err());
    }

    #[test]
    fn a_step_in_depth_fills_no_cells_between_its_two_sides() {
        // Left half of the image sees a 10 cm tall plateau, right half the board: the jump between them is an
        // occlusion edge, and no triangle may span it.
        let k = PinholeIntrinsics::from_vertical_fov(160, 120, 58f32.to_radians()).expect("valid");
        let mut image = flat_board(&k, 0.4);
        for v in 0..120 {
            for u in 0..80 {
                image.depth_m_mut()[v * 160 + u] = 0.3;
            }
        }
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        map.integrate(&image, &k, &looking_down(0.4))
            .expect("integrates");
        let grid = *map.grid();
        let mut occupied_cols = Vec::new();
        let row = grid.cell_of(0.0, 0.9).expect("inside").0;
        for col in 0..grid.cols {
            if map.state(row, col) == CellState::Occupied {
                occupied_cols.push(col);
            }
        }
        // The plateau ends at x = 0 (the optical axis); nothing occupied beyond the cell that holds x = 0.
        let edge_col = grid.cell_of(0.0, 0.9).expect("inside").1;
        assert!(
            occupied_cols.iter().all(|&c| c <= edge_col),
            "{:?}",
            occupied_cols.last()
        );
        assert!(!occupied_cols.is_empty());
    }
}
