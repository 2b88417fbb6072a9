//! Integration of one depth frame into the map.
//!
//! The frame is turned into world points; every cell that receives a point, or that lies under a triangle of
//! three neighbouring pixels on one surface, is observed once. Its highest measurement in the frame decides the
//! update: more than `occupied_height_m` above the board is a hit (an object), lower is a miss (the board). The
//! triangles make the observed set independent of the image resolution: without them, grazing views of the
//! far board leave holes between pixel footprints that grow as the image shrinks.
//!
//! Nothing here knows about the simulator: a real camera's frame, intrinsics and `world_from_camera` go through
//! the same code.

use glam::{Affine3A, Vec3};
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
    /// Grid coordinates `(col, row)` of each pixel's point, possibly outside the grid; `i32::MIN` where invalid.
    cells: Vec<(i32, i32)>,
}

impl FrameScratch {
    pub(crate) fn new(cells: usize) -> Self {
        Self { top_z: vec![f32::NEG_INFINITY; cells], top_label: vec![LABEL_NONE; cells], ..Self::default() }
    }

    #[inline]
    fn touch(&mut self, index: usize, z: f32, label: u16) {
        let top = &mut self.top_z[index];
        if *top == f32::NEG_INFINITY {
            self.touched.push(index as u32);
        }
        if z > *top {
            *top = z;
            self.top_label[index] = label;
        }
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

/// Continuous grid coordinates of a world point, with cell centres at integers.
#[inline]
fn grid_coords(map: &OccupancyHeightMap, p: Vec3) -> (f32, f32) {
    let g = &map.grid;
    ((p.x - g.x_min_m) / g.cell_size_m - 0.5, (p.y - g.y_min_m) / g.cell_size_m - 0.5)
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
            return Err(MapError::InvalidPose("world_from_camera has non-finite entries".into()));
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
        let [z_lo, z_hi] = self.config.z_range_m;
        let mut stats = FrameIntegration::default();

        // 1. World points, and the cells they fall in.
        scratch.points.clear();
        scratch.points.reserve(w * h);
        scratch.cells.clear();
        scratch.cells.reserve(w * h);
        const NO_CELL: (i32, i32) = (i32::MIN, i32::MIN);
        let g = self.grid;
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let d = depth[i];
                if !DepthImage::is_valid_depth(d) {
                    stats.invalid_pixels += 1;
                    scratch.points.push(Vec3::NAN);
                    scratch.cells.push(NO_CELL);
                    continue;
                }
                stats.valid_pixels += 1;
                let p = world_from_camera.transform_point3(intrinsics.ray_through_pixel(u as u32, v as u32) * d);
                if !(p.z >= z_lo && p.z <= z_hi) {
                    scratch.points.push(Vec3::NAN);
                    scratch.cells.push(NO_CELL);
                    continue;
                }
                scratch.points.push(p);
                let col = ((p.x - g.x_min_m) / g.cell_size_m).floor().clamp(-1e9, 1e9) as i32;
                let row = ((p.y - g.y_min_m) / g.cell_size_m).floor().clamp(-1e9, 1e9) as i32;
                scratch.cells.push((col, row));
                if let Some((row, col)) = self.grid.cell_of(p.x, p.y) {
                    stats.points_in_map += 1;
                    let label = labels.map_or(LABEL_NONE, |l| l[i]);
                    scratch.touch(self.grid.index(row, col), p.z, label);
                }
            }
        }

        // 2. Surface triangles between neighbouring pixels.
        if self.config.surface_fill && w > 1 && h > 1 {
            let camera_origin = world_from_camera.translation.into();
            let min_cos = self.config.max_incidence_deg.to_radians().cos();
            let max_edge_sq = self.config.max_triangle_edge_m * self.config.max_triangle_edge_m;
            let filter = TriangleFilter { camera_origin, min_cos, max_edge_sq };
            for v in 0..h - 1 {
                for u in 0..w - 1 {
                    let i00 = v * w + u;
                    let (i10, i01, i11) = (i00 + 1, i00 + w, i00 + w + 1);
                    for tri in [[i00, i10, i01], [i10, i11, i01]] {
                        let c = tri.map(|i| scratch.cells[i]);
                        if c.contains(&NO_CELL) || within_two_by_two(&c) {
                            continue;
                        }
                        let p = tri.map(|i| scratch.points[i]);
                        if !filter.is_surface(&p) {
                            continue;
                        }
                        let top = (0..3).fold(0, |best, k| if p[k].z > p[best].z { k } else { best });
                        let label = labels.map_or(LABEL_NONE, |l| l[tri[top]]);
                        self.fill_triangle(scratch, &p, label);
                    }
                }
            }
        }

        // 3. One update per observed cell.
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

    /// Touches every cell whose centre lies under the xy projection of a world triangle, at the triangle's
    /// height there.
    fn fill_triangle(&self, scratch: &mut FrameScratch, p: &[Vec3; 3], label: u16) {
        let g = [grid_coords(self, p[0]), grid_coords(self, p[1]), grid_coords(self, p[2])];
        let edge = |a: (f32, f32), b: (f32, f32), c: (f32, f32)| (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        let area = edge(g[0], g[1], g[2]);
        if area.abs() < 1e-6 {
            return;
        }
        let min_x = g[0].0.min(g[1].0).min(g[2].0).ceil().max(0.0);
        let max_x = g[0].0.max(g[1].0).max(g[2].0).floor().min(self.grid.cols as f32 - 1.0);
        let min_y = g[0].1.min(g[1].1).min(g[2].1).ceil().max(0.0);
        let max_y = g[0].1.max(g[1].1).max(g[2].1).floor().min(self.grid.rows as f32 - 1.0);
        if min_x > max_x || min_y > max_y {
            return;
        }
        let inv_area = 1.0 / area;
        for row in min_y as usize..=max_y as usize {
            for col in min_x as usize..=max_x as usize {
                let c = (col as f32, row as f32);
                let b0 = edge(g[1], g[2], c) * inv_area;
                let b1 = edge(g[2], g[0], c) * inv_area;
                let b2 = edge(g[0], g[1], c) * inv_area;
                if b0 < 0.0 || b1 < 0.0 || b2 < 0.0 {
                    continue;
                }
                let z = b0 * p[0].z + b1 * p[1].z + b2 * p[2].z;
                scratch.touch(self.grid.index(row, col), z, label);
            }
        }
    }
}

/// Whether the cells of a triangle's corners fit in a 2 x 2 block. Such a triangle covers no cell centre outside
/// its corners' own cells (a linear bound on x + y or x - y separates the fourth centre), so it adds nothing the
/// points did not: the common case at full resolution, skipped before any floating-point work.
#[inline]
fn within_two_by_two(cells: &[(i32, i32); 3]) -> bool {
    let (c0, c1, c2) = (cells[0], cells[1], cells[2]);
    let span = |a: i32, b: i32, c: i32| a.max(b).max(c) - a.min(b).min(c);
    span(c0.0, c1.0, c2.0) <= 1 && span(c0.1, c1.1, c2.1) <= 1
}

/// Decides whether three neighbouring depth points lie on one surface or straddle a depth jump.
struct TriangleFilter {
    camera_origin: Vec3,
    min_cos: f32,
    max_edge_sq: f32,
}

impl TriangleFilter {
    #[inline]
    fn is_surface(&self, p: &[Vec3; 3]) -> bool {
        let (e1, e2, e3) = (p[1] - p[0], p[2] - p[0], p[2] - p[1]);
        if e1.length_squared() > self.max_edge_sq
            || e2.length_squared() > self.max_edge_sq
            || e3.length_squared() > self.max_edge_sq
        {
            return false;
        }
        let normal = e1.cross(e2);
        let ray = (p[0] + p[1] + p[2]) / 3.0 - self.camera_origin;
        let denom = normal.length() * ray.length();
        denom > 0.0 && normal.dot(ray).abs() >= self.min_cos * denom
    }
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
        DepthImage::new(k.width, k.height, vec![height_m; k.pixel_count()], None).expect("sizes match")
    }

    #[test]
    fn a_board_seen_from_above_is_observed_and_not_occupied() {
        let k = PinholeIntrinsics::from_vertical_fov(160, 120, 58f32.to_radians()).expect("valid");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        let stats = map.integrate(&flat_board(&k, 0.4), &k, &looking_down(0.4)).expect("integrates");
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
        let stats = map.integrate(&image, &k, &looking_down(0.4)).expect("integrates");
        assert_eq!(stats.invalid_pixels, k.pixel_count().div_ceil(3));
        assert!(map.log_odds().iter().all(|l| l.is_finite()));
        assert!(map.height_m().iter().all(|h| h.is_nan() || h.abs() < 1e-3));
    }

    #[test]
    fn a_frame_of_invalid_pixels_changes_nothing() {
        let k = PinholeIntrinsics::from_vertical_fov(64, 48, 1.0).expect("valid");
        let image = DepthImage::new(64, 48, vec![0.0; 64 * 48], None).expect("sizes");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        let stats = map.integrate(&image, &k, &looking_down(0.4)).expect("integrates");
        assert_eq!(stats.observed_cells, 0);
        assert_eq!(map.entropy(), 1.0);
    }

    #[test]
    fn mismatched_sizes_and_bad_poses_are_errors() {
        let k = PinholeIntrinsics::from_vertical_fov(64, 48, 1.0).expect("valid");
        let image = DepthImage::new(32, 24, vec![0.5; 32 * 24], None).expect("sizes");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        assert!(matches!(map.integrate(&image, &k, &looking_down(0.4)), Err(MapError::InvalidDepthImage(_))));
        let image = DepthImage::new(64, 48, vec![0.5; 64 * 48], None).expect("sizes");
        let mut pose = looking_down(0.4);
        pose.translation.x = f32::NAN;
        assert!(matches!(map.integrate(&image, &k, &pose), Err(MapError::InvalidPose(_))));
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
        map.integrate(&image, &k, &looking_down(0.4)).expect("integrates");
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
        assert!(occupied_cols.iter().all(|&c| c <= edge_col), "{:?}", occupied_cols.last());
        assert!(!occupied_cols.is_empty());
    }
}
