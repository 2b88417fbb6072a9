//! Predicted information gain of candidate views: rays from a candidate camera through the map's 2.5D column
//! model, scored three ways. The shared engine of RSE and GMC.

use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vpush_map::{OccupancyHeightMap, RayEnd};
use vpush_sim::{CameraConfig, ToolTipPose};

use crate::PlanError;

/// How candidate views are probed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GainConfig {
    /// Rays across the image width (a regular grid of pixel centres).
    pub rays_x: u32,
    /// Rays across the image height.
    pub rays_y: u32,
    /// Unknown cells are unknown space up to this height above the board (the tallest objects); above it a ray
    /// is in free air, and only the part of each ray below it is scored.
    pub unknown_column_height_m: f32,
    /// RSE visibility: the paper's product of (1 - p) over the cells before, or the reference code's product of
    /// p (a known quirk, baselines-and-formats.md 1a).
    pub rse_visibility_uses_p: bool,
    /// GMC: an unknown cell counts as covered by a view when its visibility along the ray exceeds this.
    pub gmc_min_visibility: f32,
}

impl Default for GainConfig {
    fn default() -> Self {
        Self { rays_x: 32, rays_y: 24, unknown_column_height_m: 0.25, rse_visibility_uses_p: false, gmc_min_visibility: 0.3 }
    }
}

/// The rays of one candidate view, in the world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewRays {
    /// Camera centre.
    pub origin: Vec3,
    /// One direction per probed pixel.
    pub directions: Vec<Vec3>,
    /// Ray length: the camera's far limit.
    pub max_range_m: f32,
}

impl ViewRays {
    /// The probe rays of a tool-tip pose for a camera.
    pub fn new(camera: &CameraConfig, pose: &ToolTipPose, config: &GainConfig) -> Result<Self, PlanError> {
        let world_from_camera = camera.world_from_camera(pose)?;
        let k = camera.intrinsics()?;
        let (nx, ny) = (config.rays_x.max(1), config.rays_y.max(1));
        let mut directions = Vec::with_capacity((nx * ny) as usize);
        for j in 0..ny {
            for i in 0..nx {
                let u = (i as f32 + 0.5) / nx as f32 * k.width as f32;
                let v = (j as f32 + 0.5) / ny as f32 * k.height as f32;
                let ray = Vec3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
                directions.push(world_from_camera.transform_vector3(ray));
            }
        }
        Ok(Self { origin: world_from_camera.translation.into(), directions, max_range_m: camera.far_m })
    }
}

/// The scores of one view.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewScore {
    /// Rays that would end in a cell unknown now: the plain predicted gain.
    pub revealed: f32,
    /// Rear side entropy.
    pub rse: f32,
    /// GMC's local information gain: visibility-weighted entropy of the unknown cells along the rays.
    pub gmc_local: f32,
    /// Unknown cells this view covers with visibility above `gmc_min_visibility`, sorted, deduplicated (only
    /// when asked for).
    pub covered: Vec<u32>,
}

/// Binary entropy in nats.
fn entropy(p: f32) -> f32 {
    if p <= 0.0 || p >= 1.0 {
        0.0
    } else {
        -p * p.ln() - (1.0 - p) * (1.0 - p).ln()
    }
}

/// GMC's piecewise-linear visibility of a cell of occupancy p (baselines-and-formats.md 1b).
fn gmc_visibility(p: f32) -> f32 {
    if p < 0.45 {
        1.0
    } else if p > 0.65 {
        0.0
    } else {
        (0.65 - p) / 0.2
    }
}

/// What a cell is to the scorers, precomputed once per planning step for every cell of the evaluation
/// region (the occupancy probability needs an `exp`, the state two loads: both add up over millions of visits).
#[derive(Clone, Copy)]
enum Seen {
    /// Outside the evaluation region: not part of the map's question.
    Outside,
    /// Unknown space.
    Unknown,
    /// Known, with this occupancy probability.
    Known(f32),
}

/// The per-cell table the scorers read.
pub struct ProbeGrid {
    cells: Vec<Seen>,
}

impl ProbeGrid {
    /// The table of a map.
    pub fn new(map: &OccupancyHeightMap) -> Self {
        let mut cells = vec![Seen::Outside; map.grid().cell_count()];
        let r = map.evaluation_region();
        for row in r.row_begin..r.row_end {
            for col in r.col_begin..r.col_end {
                let i = map.grid().index(row, col);
                cells[i] = if map.counts_as_unknown(i) { Seen::Unknown } else { Seen::Known(map.probability_at(i)) };
            }
        }
        Self { cells }
    }
}

/// Scores one view.
pub fn score_view(map: &OccupancyHeightMap, rays: &ViewRays, config: &GainConfig, want_covered: bool) -> ViewScore {
    score_view_with(map, &ProbeGrid::new(map), rays, config, want_covered)
}

fn score_view_with(
    map: &OccupancyHeightMap,
    probe: &ProbeGrid,
    rays: &ViewRays,
    config: &GainConfig,
    want_covered: bool,
) -> ViewScore {
    let mut score = ViewScore::default();
    let region = map.evaluation_region();
    let h_unknown = entropy(0.5);
    for &direction in &rays.directions {
        // RSE state, and the state before the last visited cell (the end cell is visited too).
        let (mut ray_ig, mut p_vis, mut prev_unknown) = (0.0f32, 1.0f32, false);
        let mut before_last = (0.0f32, 1.0f32, false);
        let mut gmc_vis = 1.0f32;
        let end = map.march_ray_within(region, config.unknown_column_height_m, rays.origin, direction, rays.max_range_m, |visit| {
            before_last = (ray_ig, p_vis, prev_unknown);
            match probe.cells[visit.index] {
                Seen::Outside => {}
                Seen::Unknown => {
                    prev_unknown = true;
                    ray_ig += p_vis * h_unknown;
                    p_vis *= 0.5;
                    score.gmc_local += gmc_vis * h_unknown;
                    if want_covered && gmc_vis > config.gmc_min_visibility {
                        score.covered.push(visit.index as u32);
                    }
                    gmc_vis *= gmc_visibility(0.5);
                }
                Seen::Known(p) => {
                    prev_unknown = false;
                    ray_ig = 0.0;
                    p_vis *= if config.rse_visibility_uses_p { p } else { 1.0 - p };
                    gmc_vis *= gmc_visibility(p);
                }
            }
            // Flush vanishing visibilities to zero: products of many factors below 1 otherwise sink into
            // subnormal floats, whose multiplications were a third of the planning time.
            if p_vis < 1e-20 {
                p_vis = 0.0;
            }
            if gmc_vis < 1e-20 {
                gmc_vis = 0.0;
            }
            true
        });
        let end_cell = match end {
            RayEnd::Board(c) | RayEnd::Column(c) => Some(c),
            RayEnd::Open => None,
        };
        match end_cell.map(|c| probe.cells[c]) {
            Some(Seen::Unknown) => score.revealed += 1.0,
            Some(Seen::Known(p)) => {
                // RSE: the unknown run right in front of a known surface, seen from this view.
                let (ig, vis, unknown_before) = before_last;
                if unknown_before {
                    score.rse += ig + vis * entropy(p);
                }
            }
            Some(Seen::Outside) | None => {}
        }
    }
    if want_covered {
        score.covered.sort_unstable();
        score.covered.dedup();
    }
    score
}

/// Scores many views in parallel.
pub fn score_views(map: &OccupancyHeightMap, views: &[&ViewRays], config: &GainConfig, want_covered: bool) -> Vec<ViewScore> {
    let probe = ProbeGrid::new(map);
    views.par_iter().map(|rays| score_view_with(map, &probe, rays, config, want_covered)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use vpush_map::MapConfig;

    fn rays_looking_down(x: f32, y: f32) -> ViewRays {
        // A small bundle pointing steeply down and slightly forward.
        let mut directions = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                directions.push(Vec3::new(0.01 * i as f32, 0.3 + 0.01 * j as f32, -1.0));
            }
        }
        ViewRays { origin: Vec3::new(x, y, 1.25), directions, max_range_m: 1.0 }
    }

    fn observe_region(map: &mut OccupancyHeightMap, height: impl Fn(usize, usize) -> Option<f32>) {
        let r = map.evaluation_region();
        for row in r.row_begin..r.row_end {
            for col in r.col_begin..r.col_end {
                if let Some(h) = height(row, col) {
                    let i = map.grid().index(row, col);
                    for _ in 0..3 {
                        map.observe_cell(i, h, 1);
                    }
                }
            }
        }
    }

    #[test]
    fn a_view_of_a_fully_known_map_gains_nothing() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        observe_region(&mut map, |_, _| Some(0.0));
        let score = score_view(&map, &rays_looking_down(0.0, 0.7), &GainConfig::default(), true);
        assert_eq!(score.revealed, 0.0);
        assert_eq!(score.rse, 0.0);
        assert_eq!(score.gmc_local, 0.0);
        assert!(score.covered.is_empty());
    }

    #[test]
    fn a_view_onto_unknown_space_behind_an_object_beats_a_view_of_free_board() {
        // A wall of known 10 cm columns at y in [0.84, 0.86], unknown behind it (y > 0.86), free board elsewhere.
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let grid = *map.grid();
        observe_region(&mut map, |row, col| {
            let [_, y] = grid.cell_centre(row, col);
            let _ = col;
            if (0.84..0.86).contains(&y) {
                Some(0.10)
            } else if y < 0.84 {
                Some(0.0)
            } else {
                None
            }
        });
        // Both bundles land about 10 cm further into the shelf: at y = 0.98 (unknown, behind the wall of columns)
        // and y = 0.75 (free board).
        let behind = score_view(&map, &rays_looking_down(0.0, 0.88), &GainConfig::default(), true);
        let board = score_view(&map, &rays_looking_down(0.0, 0.65), &GainConfig::default(), true);
        assert!(behind.revealed > board.revealed, "{behind:?} {board:?}");
        assert!(behind.gmc_local > board.gmc_local);
        assert!(!behind.covered.is_empty());
        assert_eq!(board.revealed, 0.0);
    }
}
