//! What the view-gain predictor sees: the map as a small multi-channel image, and each candidate view as a fan
//! of probe rays with the image pixels they cross.
//!
//! The map input has three channels over the evaluation region at [`INPUT_ROWS`] x [`INPUT_COLS`] pixels (8.1 mm
//! squares): the share of the pixel's cells that count as unknown, the share that are occupied, and the
//! tallest occupied cell's height over [`HEIGHT_SCALE_M`]. Each is quantised to a byte, so the stored
//! training input and the live planner's input are one computation.
//!
//! A candidate is a [`ProbeFan`] of rays through its image. Each ray is looked up where it crosses the
//! horizontal planes [`PLANE_HEIGHTS_M`] above the board, on the network's feature grid (half the input's
//! resolution): the higher crossings say what stands in front of the board point the ray would see. What a
//! ray can reveal is at most its footprint on the board (its solid angle at that distance over the
//! incidence, in cells); the network predicts which share of it is revealed.

use serde::{Deserialize, Serialize};
use vpush_map::{CellState, OccupancyHeightMap};
use vpush_sim::{CameraConfig, ToolTipPose};
use vpush_views::{GainConfig, ViewRays};

use crate::map_input::{INPUT_COLS, INPUT_ROWS};
use crate::LearnError;

/// Channels of the map input.
pub const GAIN_INPUT_CHANNELS: usize = 3;
/// Bytes of one map input.
pub const GAIN_INPUT_LEN: usize = GAIN_INPUT_CHANNELS * INPUT_ROWS * INPUT_COLS;
/// The height that maps to 255 in the height channel (above the tallest objects of the catalogue).
pub const HEIGHT_SCALE_M: f32 = 0.3;
/// The probe rays of a candidate: a grid across and down its image. Part of a model (its per-ray share is
/// learned for rays of this solid angle), so recorded with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProbeFan {
    /// Rays across the image.
    pub rays_x: u32,
    /// Rays down the image.
    pub rays_y: u32,
}

impl Default for ProbeFan {
    fn default() -> Self {
        Self {
            rays_x: 8,
            rays_y: 6,
        }
    }
}

impl ProbeFan {
    /// Rays per candidate.
    pub fn rays(&self) -> usize {
        (self.rays_x * self.rays_y) as usize
    }
}
/// Heights above the board at which each ray is looked up, metres.
pub const PLANE_HEIGHTS_M: [f32; 4] = [0.0, 0.04, 0.08, 0.16];
/// Planes per ray.
pub const PLANES: usize = PLANE_HEIGHTS_M.len();
/// Rows of the feature grid the rays are looked up on.
pub const FEATURE_ROWS: usize = INPUT_ROWS / 2;
/// Columns of the feature grid.
pub const FEATURE_COLS: usize = INPUT_COLS / 2;
/// Pixels of the feature grid; also the index of "outside the region" (a zero feature).
pub const FEATURE_PIXELS: usize = FEATURE_ROWS * FEATURE_COLS;
/// Geometric values per ray: board distance (m), |cos| of its angle to the vertical, and per plane whether
/// the crossing lies inside the region.
pub const RAY_GEOMETRY_LEN: usize = 2 + PLANES;
/// Most cells one ray's footprint may count (grazing rays).
const MAX_FOOTPRINT_CELLS: f32 = 20_000.0;

/// The map input of a live map, `[channel][row][col]` bytes (row 0 at the region's lowest y).
pub fn gain_input_from_map(map: &OccupancyHeightMap) -> Vec<u8> {
    let region = map.evaluation_region();
    let grid = map.grid();
    let (rows, cols) = (
        region.row_end - region.row_begin,
        region.col_end - region.col_begin,
    );
    let pixels = INPUT_ROWS * INPUT_COLS;
    let (mut cells, mut unknown, mut occupied) =
        (vec![0u32; pixels], vec![0u32; pixels], vec![0u32; pixels]);
    let mut tallest = vec![0.0f32; pixels];
    for r in 0..rows {
        let pr = r * INPUT_ROWS / rows.max(1);
        for c in 0..cols {
            let p = pr * INPUT_COLS + c * INPUT_COLS / cols.max(1);
            let i = grid.index(region.row_begin + r, region.col_begin + c);
            cells[p] += 1;
            if map.counts_as_unknown(i) {
                unknown[p] += 1;
            } else if map.state_at(i) == CellState::Occupied {
                occupied[p] += 1;
                tallest[p] = tallest[p].max(map.height_m()[i]);
            }
        }
    }
    let mut out = vec![0u8; GAIN_INPUT_LEN];
    let share = |k: u32, n: u32| ((255 * k + n / 2) / n.max(1)) as u8;
    for p in 0..pixels {
        // A pixel with no cells (a region smaller than the input) reads as unknown.
        let n = cells[p];
        out[p] = if n == 0 { 255 } else { share(unknown[p], n) };
        out[pixels + p] = share(occupied[p], n);
        out[2 * pixels + p] = (tallest[p] / HEIGHT_SCALE_M * 255.0)
            .round()
            .clamp(0.0, 255.0) as u8;
    }
    out
}

/// The probe rays of one candidate on the feature grid.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewRayLookups {
    /// Per ray and plane (`[ray][plane]`), the feature pixel it crosses, [`FEATURE_PIXELS`] when outside.
    pub pixels: Vec<u32>,
    /// Per ray, [`RAY_GEOMETRY_LEN`] values.
    pub geometry: Vec<f32>,
    /// Per ray, the cells of its footprint on the board (0 for a ray that does not reach the interior).
    pub footprint_cells: Vec<f32>,
}

/// Where a map's evaluation region lies, for looking rays up on the feature grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionFrame {
    x_lo: f32,
    y_lo: f32,
    width_m: f32,
    depth_m: f32,
    board_z_m: f32,
    cell_area_m2: f32,
}

impl RegionFrame {
    /// The frame of a map's evaluation region.
    pub fn of_map(map: &OccupancyHeightMap) -> Self {
        let (g, r) = (map.grid(), map.evaluation_region());
        Self {
            x_lo: g.x_min_m + r.col_begin as f32 * g.cell_size_m,
            y_lo: g.y_min_m + r.row_begin as f32 * g.cell_size_m,
            width_m: (r.col_end - r.col_begin) as f32 * g.cell_size_m,
            depth_m: (r.row_end - r.row_begin) as f32 * g.cell_size_m,
            board_z_m: map.config().board_top_z_m,
            cell_area_m2: g.cell_size_m * g.cell_size_m,
        }
    }

    /// The feature pixel under a world point, if inside the region.
    fn pixel_of(&self, x: f32, y: f32) -> Option<u32> {
        let fc = (x - self.x_lo) / self.width_m * FEATURE_COLS as f32;
        let fr = (y - self.y_lo) / self.depth_m * FEATURE_ROWS as f32;
        let inside = fc >= 0.0 && fr >= 0.0 && fc < FEATURE_COLS as f32 && fr < FEATURE_ROWS as f32;
        inside.then(|| fr as u32 * FEATURE_COLS as u32 + fc as u32)
    }

    /// The probe rays of a candidate pose for a camera.
    pub fn lookups(
        &self,
        camera: &CameraConfig,
        pose: &ToolTipPose,
        fan: ProbeFan,
    ) -> Result<ViewRayLookups, LearnError> {
        let probe = GainConfig {
            rays_x: fan.rays_x,
            rays_y: fan.rays_y,
            ..GainConfig::default()
        };
        let rays = ViewRays::new(camera, pose, &probe)
            .map_err(|e| LearnError::Data(format!("candidate view: {e}")))?;
        let mut out = ViewRayLookups {
            pixels: Vec::with_capacity(fan.rays() * PLANES),
            geometry: Vec::with_capacity(fan.rays() * RAY_GEOMETRY_LEN),
            footprint_cells: Vec::with_capacity(fan.rays()),
        };
        let o = rays.origin;
        for d in &rays.directions {
            let down = d.z < -1e-6;
            let mut inside = [0.0f32; PLANES];
            let mut board_distance = 0.0f32;
            for (k, h) in PLANE_HEIGHTS_M.iter().enumerate() {
                let t = if down {
                    (self.board_z_m + h - o.z) / d.z
                } else {
                    -1.0
                };
                let pixel = (t > 0.0 && t <= rays.max_range_m)
                    .then(|| self.pixel_of(o.x + t * d.x, o.y + t * d.y))
                    .flatten();
                inside[k] = f32::from(u8::from(pixel.is_some()));
                out.pixels.push(pixel.unwrap_or(FEATURE_PIXELS as u32));
                if k == 0 && t > 0.0 && t <= rays.max_range_m {
                    board_distance = t;
                }
            }
            let incidence = d.z.abs().max(0.05);
            // Only the board interior counts: a ray that meets the board outside it reveals nothing there.
            let footprint = if board_distance > 0.0 && inside[0] > 0.0 {
                (rays.solid_angle_sr * board_distance * board_distance
                    / incidence
                    / self.cell_area_m2)
                    .clamp(1.0, MAX_FOOTPRINT_CELLS)
            } else {
                0.0
            };
            out.geometry.push(board_distance);
            out.geometry.push(d.z.abs());
            out.geometry.extend_from_slice(&inside);
            out.footprint_cells.push(footprint);
        }
        Ok(out)
    }
}

/// A pose as the five numbers the dataset stores.
pub fn pose_values(pose: &ToolTipPose) -> [f32; 5] {
    [pose.x_m, pose.y_m, pose.z_m, pose.yaw_deg, pose.pitch_deg]
}

/// The pose of five stored numbers.
pub fn pose_of_values(v: &[f32; 5]) -> ToolTipPose {
    ToolTipPose {
        x_m: v[0],
        y_m: v[1],
        z_m: v[2],
        yaw_deg: v[3],
        pitch_deg: v[4],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vpush_map::MapConfig;

    #[test]
    fn a_fresh_map_reads_all_unknown_and_an_observed_object_shows_in_its_channels() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let input = gain_input_from_map(&map);
        let pixels = INPUT_ROWS * INPUT_COLS;
        assert!(input[..pixels].iter().all(|&v| v == 255));
        assert!(input[pixels..].iter().all(|&v| v == 0));
        // Observe the region's first 8 x 8 cells as a 0.15 m tall object, many times so that it is occupied.
        let r = map.evaluation_region();
        for _ in 0..5 {
            for row in r.row_begin..r.row_begin + 8 {
                for col in r.col_begin..r.col_begin + 8 {
                    let i = map.grid().index(row, col);
                    map.observe_cell(i, 0.15, 1);
                }
            }
        }
        let input = gain_input_from_map(&map);
        assert_eq!(input[0], 0, "the first pixel is observed");
        assert_eq!(input[pixels], 255, "and occupied");
        assert_eq!(
            input[2 * pixels],
            (0.15f32 / HEIGHT_SCALE_M * 255.0).round() as u8
        );
        assert_eq!(input[pixels - 1], 255, "the far corner is still unknown");
    }

    #[test]
    fn a_view_down_onto_the_region_sees_it_and_a_view_up_sees_nothing() {
        let map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let frame = RegionFrame::of_map(&map);
        let camera = CameraConfig::default();
        // Straight down over the region's centre, from 0.4 m above the board.
        let centre_x = frame.x_lo + frame.width_m / 2.0;
        let centre_y = frame.y_lo + frame.depth_m / 2.0;
        let pose = ToolTipPose {
            x_m: centre_x,
            y_m: centre_y,
            z_m: frame.board_z_m + 0.4,
            yaw_deg: 0.0,
            pitch_deg: 90.0,
        };
        let fan = ProbeFan::default();
        let lookups = frame.lookups(&camera, &pose, fan).expect("lookups");
        assert_eq!(lookups.footprint_cells.len(), fan.rays());
        for (k, &f) in lookups.footprint_cells.iter().enumerate() {
            let inside = lookups.pixels[k * PLANES] < FEATURE_PIXELS as u32;
            assert_eq!(
                f >= 1.0,
                inside,
                "ray {k}: a footprint exactly where it meets the interior"
            );
        }
        let on_board = (0..fan.rays())
            .filter(|&k| lookups.pixels[k * PLANES] < FEATURE_PIXELS as u32)
            .count();
        assert!(on_board >= fan.rays() / 2, "{on_board} rays on the board");
        // The inside flags say the same as the pixels.
        for k in 0..fan.rays() * PLANES {
            let inside = lookups.geometry[(k / PLANES) * RAY_GEOMETRY_LEN + 2 + k % PLANES];
            assert_eq!(inside == 1.0, lookups.pixels[k] < FEATURE_PIXELS as u32);
        }
        // Looking up, nothing is crossed.
        let up = ToolTipPose {
            pitch_deg: -60.0,
            ..pose
        };
        let lookups = frame.lookups(&camera, &up, fan).expect("lookups");
        assert!(lookups.footprint_cells.iter().all(|&f| f == 0.0));
        assert!(lookups.pixels.iter().all(|&p| p == FEATURE_PIXELS as u32));
    }
}
