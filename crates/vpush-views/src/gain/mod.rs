//! Predicted information gain of candidate views: rays from a candidate camera through the map's 2.5D column
//! model, scored three ways. The shared engine of RSE and GMC.

mod lockstep;

use lockstep::LaneTable;

use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vpush_core::setting::check;
use vpush_map::{ColumnTable, OccupancyHeightMap, RayEnd, UnknownRun};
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
    /// Rate at which unknown space hides a standing surface, per metre the ray travels across the board: the
    /// probability that an unknown cell crossed over a horizontal length l stops the ray is 1 - exp(-rate l).
    /// Objects stand as columns, so what counts is how much floor the ray passes over, not how steeply.
    /// 6.7 per metre is a mean free path of 15 cm, about the spacing of objects on a cluttered board.
    pub hidden_surface_per_m: f32,
    /// RSE visibility: the paper's product of (1 - p) over the unknown cells before, or the reference code's
    /// product of p (a known quirk, docs/reference.md).
    pub rse_visibility_uses_p: bool,
    /// GMC: a view covers the cell a ray ends in when the ray's visibility there exceeds this.
    pub gmc_min_visibility: f32,
    /// GMC coverage is counted on blocks of this many cells per side, so that sparse probe rays of different
    /// views that land on the same patch are seen to overlap.
    pub coverage_block_cells: usize,
    /// A ray's footprint on the surface it ends on is counted up to this many cells, so that a ray grazing the
    /// board (its incidence floored at 0.05) cannot stand for a whole region. The bound must sit above the
    /// footprints of ordinary rays: a probe ray of the default fan that meets the board covers 650 cells of 2 mm
    /// in the median (5th to 95th percentile 149 to 3,115, over the 128 candidates of 10 development scenes),
    /// and the former bound of 100 cells clipped 99 % of them, so GMC's local gain counted rays instead of area (on development scenes its top candidate kept 50 % of the best true gain per step with
    /// the bound at 100, 65 % without it).
    pub max_footprint_cells: f32,
}

impl Default for GainConfig {
    fn default() -> Self {
        Self {
            // A probe ray every 3 degrees: an object 6 cm wide half a metre away gets two or three.
            rays_x: 24,
            rays_y: 18,
            unknown_column_height_m: 0.25,
            hidden_surface_per_m: 6.7,
            rse_visibility_uses_p: false,
            gmc_min_visibility: 0.3,
            coverage_block_cells: 5,
            max_footprint_cells: 20_000.0,
        }
    }
}

impl GainConfig {
    /// Checks every value: probe-ray counts are a per-step cost, so they are bounded.
    pub fn validate(&self) -> Result<(), PlanError> {
        check("eval.gain.rays_x", self.rays_x, 1, 1024)?;
        check("eval.gain.rays_y", self.rays_y, 1, 1024)?;
        check(
            "eval.gain.unknown_column_height_m",
            self.unknown_column_height_m,
            0.0,
            3.0,
        )?;
        check(
            "eval.gain.hidden_surface_per_m",
            self.hidden_surface_per_m,
            0.0,
            1e4,
        )?;
        check(
            "eval.gain.gmc_min_visibility",
            self.gmc_min_visibility,
            0.0,
            1.0,
        )?;
        check(
            "eval.gain.coverage_block_cells",
            self.coverage_block_cells,
            1,
            1000,
        )?;
        check(
            "eval.gain.max_footprint_cells",
            self.max_footprint_cells,
            1.0,
            1e6,
        )?;
        Ok(())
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
    /// Solid angle each probe ray stands for, steradians.
    pub solid_angle_sr: f32,
}

impl ViewRays {
    /// The probe rays of a tool-tip pose for a camera.
    pub fn new(
        camera: &CameraConfig,
        pose: &ToolTipPose,
        config: &GainConfig,
    ) -> Result<Self, PlanError> {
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
        let solid_angle_sr =
            (k.width as f32 / nx as f32 / k.fx) * (k.height as f32 / ny as f32 / k.fy);
        let directions = directions
            .into_iter()
            .map(|d| d.normalize_or_zero())
            .collect();
        Ok(Self {
            origin: world_from_camera.translation.into(),
            directions,
            max_range_m: camera.far_m,
            solid_angle_sr,
        })
    }
}

/// The scores of one view.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewScore {
    /// Expected number of unknown cells the view would observe: each ray ends on the surface of the cell it
    /// reaches (its footprint there) or, with the hidden-surface probability, on something standing in unknown
    /// space before it. The predicted gain of h(M), and GMC's local gain.
    pub revealed: f32,
    /// Rear side entropy: visibility-weighted entropy of the unknown run right in front of a known surface.
    pub rse: f32,
    /// Coverage blocks (see `coverage_block_cells`) of the unknown cells this view's rays end in with
    /// visibility above `gmc_min_visibility`, sorted and deduplicated (only when asked for).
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

/// Scores one view.
pub fn score_view(
    map: &OccupancyHeightMap,
    rays: &ViewRays,
    config: &GainConfig,
    want_covered: bool,
) -> ViewScore {
    score_view_at_rates(map, &WalkTables::new(map), rays, config, want_covered, []).0
}

/// What the rays of a planning step read of the map, built once per step: which cells are unknown space and
/// where known columns stand, and the lanes' copy of it where the rays walk in lanes. The occupancy probability
/// (an `exp`) is read only where a ray ends.
struct WalkTables {
    columns: ColumnTable,
    lanes: Option<LaneTable>,
}

impl WalkTables {
    fn new(map: &OccupancyHeightMap) -> Self {
        let columns = ColumnTable::new(map);
        let lanes = LaneTable::new(map, &columns);
        Self { columns, lanes }
    }
}

/// Scores one view and, in the same walk, its revealed area at `rates_per_m` hidden-surface rates besides
/// `config`'s. The march of a ray does not depend on the rate, so the extra rates cost their arithmetic only,
/// and each rate's figure is bit for bit what a walk at that rate alone gives.
fn score_view_at_rates<const N: usize>(
    map: &OccupancyHeightMap,
    tables: &WalkTables,
    rays: &ViewRays,
    config: &GainConfig,
    want_covered: bool,
    rates_per_m: [f32; N],
) -> (ViewScore, [f32; N]) {
    let mut score = ViewScore::default();
    let mut revealed_at_rates = [0.0f32; N];
    let columns = &tables.columns;
    let walk = RayWalk {
        map,
        columns,
        lanes: tables.lanes.as_ref(),
        rays,
        ceiling_m: config.unknown_column_height_m,
        constants: RayConstants::new(config, map),
        rates_per_m,
    };
    // Summed in the rays' order, however they were walked.
    for (ray, &direction) in walk.outcomes().iter().zip(&rays.directions) {
        score.revealed += ray.state.revealed;
        for (total, revealed) in revealed_at_rates.iter_mut().zip(&ray.other_revealed) {
            *total += revealed;
        }
        if let RayEnd::Board(end_cell) | RayEnd::Column(end_cell) = ray.end {
            let end = RayEndpoint {
                cell: end_cell,
                distance_m: ray.end_distance_m,
                incidence_cos: direction.z.abs().max(0.05),
            };
            let footprint = score_end(
                &mut score,
                &ray.state,
                &end,
                columns,
                map,
                rays,
                config,
                want_covered,
            );
            if let Some(footprint) = footprint {
                for (total, vis) in revealed_at_rates.iter_mut().zip(&ray.other_vis) {
                    *total += vis * footprint;
                }
            }
        }
    }
    if want_covered {
        score.covered.sort_unstable();
        score.covered.dedup();
    }
    (score, revealed_at_rates)
}

/// The walk of one view's rays through the map: what every ray needs, and what it gathers.
struct RayWalk<'a, const N: usize> {
    map: &'a OccupancyHeightMap,
    columns: &'a ColumnTable,
    /// The lanes' copy of `columns`, where the rays walk in lanes.
    lanes: Option<&'a LaneTable>,
    rays: &'a ViewRays,
    ceiling_m: f32,
    constants: RayConstants,
    rates_per_m: [f32; N],
}

impl<const N: usize> RayWalk<'_, N> {
    /// What each ray gathered, in the rays' order: eight rays at a time where the CPU has AVX2
    /// ([`lockstep`]), else one at a time; the two are the same, bit for bit.
    fn outcomes(&self) -> Vec<RayOutcome<N>> {
        match self.lanes {
            Some(table) => lockstep::walk_rays(self, table),
            None => self.outcomes_one_ray_at_a_time(),
        }
    }

    /// Each ray walked on its own ([`OccupancyHeightMap::march_ray_through`]).
    fn outcomes_one_ray_at_a_time(&self) -> Vec<RayOutcome<N>> {
        let (c, rates) = (&self.constants, &self.rates_per_m);
        let rays = self.rays;
        let ray_outcome = |&direction: &Vec3| {
            let horizontal = horizontal_share(direction);
            let mut ray = RayOutcome::unwalked();
            (ray.end, ray.end_distance_m) = self.map.march_ray_through(
                self.columns,
                self.ceiling_m,
                rays.origin,
                direction,
                rays.max_range_m,
                |run| {
                    ray.state.pass(run, horizontal, c);
                    let others = ray.other_vis.iter_mut().zip(&mut ray.other_revealed);
                    for (other, &rate) in others.zip(rates) {
                        pass_at_rate(other, run, horizontal, rate);
                    }
                },
            );
            ray
        };
        rays.directions.iter().map(ray_outcome).collect()
    }
}

/// A ray's visibility and revealed area at another hidden-surface rate: the same arithmetic as
/// [`RayState::pass`]'s, so that each rate's figure equals a walk at that rate alone.
#[inline(always)]
fn pass_at_rate(
    (vis, revealed): (&mut f32, &mut f32),
    run: UnknownRun,
    horizontal: f32,
    rate: f32,
) {
    if let UnknownRun::Cell { length_m, .. } = run {
        let x = rate * length_m * horizontal;
        let q = (x - 0.5 * x * x).clamp(0.0, 1.0);
        *revealed += *vis * q;
        *vis *= 1.0 - q;
    }
    if *vis < 1e-20 {
        *vis = 0.0;
    }
}

/// What one ray gathered on its walk, kept until the view's rays are summed in order.
#[derive(Clone, Copy, Debug)]
struct RayOutcome<const N: usize> {
    end: RayEnd,
    end_distance_m: f32,
    state: RayState,
    other_vis: [f32; N],
    other_revealed: [f32; N],
}

impl<const N: usize> RayOutcome<N> {
    /// A ray that has crossed nothing yet, open at distance 0: how a ray that misses the region ends.
    fn unwalked() -> Self {
        Self {
            end: RayEnd::Open,
            end_distance_m: 0.0,
            state: RayState::start(),
            other_vis: [1.0; N],
            other_revealed: [0.0; N],
        }
    }
}

/// The horizontal share of a unit direction: hidden surfaces stand on the board, so what a ray crosses counts by
/// its length over the board (the one value both walks must compute alike).
#[inline]
fn horizontal_share(direction: Vec3) -> f32 {
    (1.0 - direction.z * direction.z).max(0.0).sqrt()
}

/// What every ray of a view shares while it accumulates.
#[derive(Clone, Copy, Debug)]
struct RayConstants {
    hidden_surface_per_m: f32,
    h_unknown: f32,
    cell_size_m: f32,
    rse_visibility_uses_p: bool,
}

impl RayConstants {
    fn new(config: &GainConfig, map: &OccupancyHeightMap) -> Self {
        Self {
            hidden_surface_per_m: config.hidden_surface_per_m,
            h_unknown: entropy(0.5),
            cell_size_m: map.grid().cell_size_m,
            rse_visibility_uses_p: config.rse_visibility_uses_p,
        }
    }
}

/// What a ray has accumulated so far.
#[derive(Clone, Copy, Debug)]
struct RayState {
    /// Probability that nothing hidden has stopped the ray yet.
    vis: f32,
    /// Expected unknown cells observed so far on hidden surfaces.
    revealed: f32,
    /// RSE: entropy of the current unknown run, its visibility, and whether the ray is in one.
    run_ig: f32,
    rse_vis: f32,
    in_run: bool,
}

impl RayState {
    /// Before the ray has crossed anything.
    fn start() -> Self {
        Self {
            vis: 1.0,
            revealed: 0.0,
            run_ig: 0.0,
            rse_vis: 1.0,
            in_run: false,
        }
    }

    /// The ray crosses an unknown cell, or enters a known cell after unknown ones (known cells further on
    /// would change nothing more: the run is over); `horizontal` is the horizontal share of its direction.
    #[inline(always)]
    fn pass(&mut self, run: UnknownRun, horizontal: f32, c: &RayConstants) {
        if let UnknownRun::Cell { length_m, .. } = run {
            // 1 - exp(-x) to second order: x stays below 0.02 for 2 mm cells, and exp was a tenth of the
            // planning time.
            let x = c.hidden_surface_per_m * length_m * horizontal;
            let q = (x - 0.5 * x * x).clamp(0.0, 1.0);
            self.revealed += self.vis * q;
            self.vis *= 1.0 - q;
            self.in_run = true;
            self.run_ig += self.rse_vis * c.h_unknown * (length_m / c.cell_size_m);
            self.rse_vis *= if c.rse_visibility_uses_p { q } else { 1.0 - q };
        } else {
            // Air over known cells is free: it ends an unknown run and blocks nothing.
            self.in_run = false;
            self.run_ig = 0.0;
        }
        // Flush vanishing visibilities to zero: products of many factors below 1 otherwise sink into subnormal
        // floats, whose multiplications were a third of the planning time.
        if self.vis < 1e-20 {
            self.vis = 0.0;
        }
        if self.rse_vis < 1e-20 {
            self.rse_vis = 0.0;
        }
    }
}

/// Where a ray met a surface.
struct RayEndpoint {
    cell: usize,
    distance_m: f32,
    incidence_cos: f32,
}

/// What a ray's end adds: an unknown cell it still sees (GMC's revealed area and covered blocks), or the end of
/// an unknown run against a known surface (RSE). Returns the footprint in cells where the end is unknown.
#[allow(clippy::too_many_arguments)]
fn score_end(
    score: &mut ViewScore,
    state: &RayState,
    end: &RayEndpoint,
    columns: &ColumnTable,
    map: &OccupancyHeightMap,
    rays: &ViewRays,
    config: &GainConfig,
    want_covered: bool,
) -> Option<f32> {
    let g = map.grid();
    if columns.is_unknown(map, end.cell) {
        // The footprint of the ray on the board: its solid angle at that distance over the incidence.
        let d = end.distance_m;
        let cell_area = g.cell_size_m * g.cell_size_m;
        let footprint = (rays.solid_angle_sr * d * d / end.incidence_cos / cell_area)
            .max(1.0)
            .min(config.max_footprint_cells.max(1.0));
        score.revealed += state.vis * footprint;
        if want_covered && state.vis > config.gmc_min_visibility {
            let block = config.coverage_block_cells.max(1);
            let (row, col) = (end.cell / g.cols, end.cell % g.cols);
            score
                .covered
                .push(((row / block) * g.cols.div_ceil(block) + col / block) as u32);
        }
        Some(footprint)
    } else {
        if state.in_run {
            score.rse += state.run_ig + state.rse_vis * entropy(map.probability_at(end.cell));
        }
        None
    }
}

/// Scores many views in parallel.
pub fn score_views(
    map: &OccupancyHeightMap,
    views: &[&ViewRays],
    config: &GainConfig,
    want_covered: bool,
) -> Vec<ViewScore> {
    score_views_at_rates(map, views, config, want_covered, [])
        .into_iter()
        .map(|(score, [])| score)
        .collect()
}

/// Scores many views in parallel as [`score_views`] does, and with each view its revealed area (GMC's local
/// gain) at the hidden-surface rates `rates_per_m`, in the same walk: the view ranker's inputs at a third of
/// the cost of a walk per rate.
pub fn score_views_at_rates<const N: usize>(
    map: &OccupancyHeightMap,
    views: &[&ViewRays],
    config: &GainConfig,
    want_covered: bool,
    rates_per_m: [f32; N],
) -> Vec<(ViewScore, [f32; N])> {
    let tables = WalkTables::new(map);
    views
        .par_iter()
        .map(|rays| score_view_at_rates(map, &tables, rays, config, want_covered, rates_per_m))
        .collect()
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
        let directions = directions
            .into_iter()
            .map(|d: Vec3| d.normalize())
            .collect();
        ViewRays {
            origin: Vec3::new(x, y, 1.25),
            directions,
            max_range_m: 1.0,
            solid_angle_sr: 1e-4,
        }
    }

    fn observe_region(
        map: &mut OccupancyHeightMap,
        mut height: impl FnMut(usize, usize) -> Option<f32>,
    ) {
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

    /// A wall of known 10 cm columns at y in [0.84, 0.86], unknown behind it (y > 0.86), free board elsewhere.
    fn map_with_a_wall() -> OccupancyHeightMap {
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
        map
    }

    /// Every field of two rays' outcomes as bits.
    fn outcome_bits<const N: usize>(o: &RayOutcome<N>) -> (RayEnd, Vec<u32>, bool) {
        let s = &o.state;
        let mut bits = vec![o.end_distance_m, s.vis, s.revealed, s.run_ig, s.rse_vis];
        bits.extend(o.other_vis.iter().chain(&o.other_revealed));
        (
            o.end,
            bits.into_iter().map(f32::to_bits).collect(),
            s.in_run,
        )
    }

    #[test]
    fn rays_walked_in_lanes_gather_what_each_ray_walked_alone_gathers_bit_for_bit() {
        use vpush_env::{scan_views, ActionSpace, ArmInScene};
        use vpush_sim::{sample_scene, Renderer, THREE_P_VIEWS};
        let camera = vpush_sim::CameraConfig {
            width: 160,
            height: 120,
            ..Default::default()
        };
        let mut ends = [0usize; 3];
        for seed in [3, 11] {
            let scene = sample_scene(
                seed,
                &Default::default(),
                &Default::default(),
                &Default::default(),
            )
            .expect("scene");
            let renderer = Renderer::new(&scene, &camera).expect("renderer");
            let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
            scan_views(&renderer, &mut map, &THREE_P_VIEWS, seed).expect("3P");
            let arm = ArmInScene::new(&scene, &camera, Default::default());
            let tables = WalkTables::new(&map);
            let columns = &tables.columns;
            // GMC's fan and the ranker's denser one, RSE's visibility both ways.
            for (rays_x, rays_y, rse_visibility_uses_p) in [(24, 18, false), (48, 36, true)] {
                let config = GainConfig {
                    rays_x,
                    rays_y,
                    rse_visibility_uses_p,
                    ..GainConfig::default()
                };
                let space = ActionSpace::default();
                let candidates = crate::sample_candidates(32, seed, &space, &camera, &config, &arm)
                    .expect("candidates");
                for candidate in &candidates {
                    let walk = RayWalk {
                        map: &map,
                        columns,
                        lanes: None,
                        rays: &candidate.rays,
                        ceiling_m: config.unknown_column_height_m,
                        constants: RayConstants::new(&config, &map),
                        rates_per_m: [0.0, 15.0],
                    };
                    let alone = walk.outcomes_one_ray_at_a_time();
                    let Some(table) = &tables.lanes else {
                        // Only a CPU without AVX2 walks no lanes; this project's machines have it.
                        assert!(!vpush_core::cpu::has_avx2());
                        return;
                    };
                    let lanes = lockstep::walk_rays(&walk, table);
                    assert_eq!(lanes.len(), alone.len());
                    for (a, b) in lanes.iter().zip(&alone) {
                        assert_eq!(outcome_bits(a), outcome_bits(b));
                        ends[match b.end {
                            RayEnd::Board(_) => 0,
                            RayEnd::Column(_) => 1,
                            RayEnd::Open => 2,
                        }] += 1;
                    }
                }
            }
        }
        // The rays end on the board, against known columns and open, and many cross unknown space.
        assert!(ends.iter().all(|&n| n > 500), "{ends:?}");
    }

    #[test]
    fn rays_walked_in_lanes_agree_with_one_ray_walks_on_random_maps_and_odd_rays() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut compared, mut columns_hit) = (0, 0);
        for _ in 0..6 {
            // Unknown, free and occupied cells at random, columns up to 30 cm (above the 25 cm band too).
            let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
            let (p_unknown, p_column) = (rng.random_range(0.1..0.9), rng.random_range(0.0..0.3));
            observe_region(&mut map, |_, _| {
                let x: f32 = rng.random();
                (x >= p_unknown).then(|| {
                    if x < p_unknown + p_column * (1.0 - p_unknown) {
                        rng.random_range(0.005..0.3)
                    } else {
                        0.0
                    }
                })
            });
            let tables = WalkTables::new(&map);
            let Some(table) = &tables.lanes else {
                assert!(!vpush_core::cpu::has_avx2());
                return;
            };
            let [cx, cy] = map
                .grid()
                .cell_centre(map.evaluation_region().row_begin + 40, 60);
            // Odd rays among ordinary ones: along an axis, straight down, level, upwards, zero, not a number.
            let mut directions: Vec<Vec3> = (0..300)
                .map(|_| {
                    Vec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-0.2..1.0),
                        rng.random_range(-1.0..0.2),
                    )
                    .normalize_or_zero()
                })
                .collect();
            directions.extend([
                Vec3::X,
                -Vec3::X,
                Vec3::Y,
                Vec3::new(0.0, 0.6, -0.8),
                Vec3::new(0.6, 0.0, -0.8),
                -Vec3::Z,
                Vec3::Z,
                Vec3::ZERO,
                Vec3::new(f32::NAN, 0.0, -1.0),
            ]);
            // From above the board in front, from inside the band over the region and in front of it (where
            // a level ray enters the region at some distance), from far away.
            let board = map.config().board_top_z_m;
            for origin in [
                Vec3::new(cx, cy - 0.3, board + 0.4),
                Vec3::new(cx, cy + 0.05, board + 0.1),
                Vec3::new(cx, cy - 0.5, board + 0.05),
                Vec3::new(cx + 0.2, cy - 1.5, board + 0.9),
            ] {
                let rays = ViewRays {
                    origin,
                    directions: directions.clone(),
                    max_range_m: rng.random_range(0.3..2.0),
                    solid_angle_sr: 1e-4,
                };
                let walk = RayWalk {
                    map: &map,
                    columns: &tables.columns,
                    lanes: None,
                    rays: &rays,
                    ceiling_m: 0.25,
                    constants: RayConstants::new(
                        &GainConfig {
                            hidden_surface_per_m: rng.random_range(0.0..40.0),
                            rse_visibility_uses_p: rng.random(),
                            ..GainConfig::default()
                        },
                        &map,
                    ),
                    rates_per_m: [0.0, 15.0, 100.0],
                };
                let lanes = lockstep::walk_rays(&walk, table);
                for (a, b) in lanes.iter().zip(&walk.outcomes_one_ray_at_a_time()) {
                    assert_eq!(outcome_bits(a), outcome_bits(b));
                    columns_hit += usize::from(matches!(b.end, RayEnd::Column(_)));
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 6 * 4 * 309);
        assert!(columns_hit > 200, "{columns_hit}");
    }

    /// Directions of every kind for the starts' test: at random (not of unit length: the walk normalises
    /// them), with components zero of either sign and just under and over the walk's 1e-12, along the axes,
    /// zero, not a number, infinite and huge.
    fn odd_directions(rng: &mut impl rand::Rng) -> Vec<Vec3> {
        let mut directions: Vec<Vec3> = (0..400)
            .map(|_| {
                let v = Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..0.5),
                );
                // Some not of unit length: the walk normalises them.
                v * rng.random_range(0.5..2.0)
            })
            .collect();
        for tiny in [0.0, -0.0, 1e-13, -1e-13, 1e-11] {
            directions.extend([
                Vec3::new(tiny, 0.6, -0.8),
                Vec3::new(0.6, tiny, -0.8),
                Vec3::new(tiny, tiny, -1.0),
                Vec3::new(0.7, 0.7, tiny),
            ]);
        }
        directions.extend([
            Vec3::X,
            -Vec3::Y,
            Vec3::Z,
            Vec3::ZERO,
            Vec3::new(f32::NAN, 0.0, -1.0),
            Vec3::new(f32::INFINITY, 1.0, -1.0),
            Vec3::new(1e30, 1e30, -1e30),
        ]);
        directions
    }

    /// A start's every field as bits, with its ray and horizontal share.
    fn start_bits(
        (ray, w, h): &(usize, vpush_map::TableWalk, f32),
    ) -> (usize, [u32; 10], [i64; 7]) {
        let floats = [
            w.t0,
            w.t1,
            w.t_next_col,
            w.t_next_row,
            w.dt_col,
            w.dt_row,
            w.origin_z,
            w.dz,
            w.z_level,
            *h,
        ];
        let ints = [
            w.index,
            w.local,
            w.step_col,
            w.index_row_step,
            w.local_row_step,
            w.cols_left,
            w.rows_left,
        ];
        (*ray, floats.map(f32::to_bits), ints)
    }

    #[test]
    fn ray_starts_in_lanes_are_table_walks_bit_for_bit() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let map = map_with_a_wall();
        let tables = WalkTables::new(&map);
        let (g, region) = (*map.grid(), map.evaluation_region());
        let board = map.config().board_top_z_m;
        // The region's edges in metres, as the walk computes them: origins exactly on them.
        let x_lo = g.x_min_m + region.col_begin as f32 * g.cell_size_m;
        let y_lo = g.y_min_m + region.row_begin as f32 * g.cell_size_m;
        let x_hi = g.x_min_m + region.col_end as f32 * g.cell_size_m;
        let directions = odd_directions(&mut rng);
        let (mut compared, mut started) = (0, 0);
        for origin in [
            Vec3::new(0.0, 0.4, board + 0.4),
            Vec3::new(x_lo, y_lo, board + 0.1),
            Vec3::new(x_hi, y_lo - 0.2, board + 0.2),
            Vec3::new(-0.2, 0.9, board + 0.05),
            Vec3::new(0.1, 0.8, board + 0.6),
            Vec3::new(0.1, 0.8, board - 0.05),
            Vec3::new(3.0, -2.0, board + 1.0),
        ] {
            for (ceiling_m, max_range_m) in [(0.25, 1.5), (f32::INFINITY, 0.4), (0.05, 3.0)] {
                let rays = ViewRays {
                    origin,
                    directions: directions.clone(),
                    max_range_m,
                    solid_angle_sr: 1e-4,
                };
                let walk = RayWalk {
                    map: &map,
                    columns: &tables.columns,
                    lanes: None,
                    rays: &rays,
                    ceiling_m,
                    constants: RayConstants::new(&GainConfig::default(), &map),
                    rates_per_m: [],
                };
                let Some(lanes) = lockstep::starts_in_lanes(&walk) else {
                    assert!(!vpush_core::cpu::has_avx2());
                    return;
                };
                let alone: Vec<_> = rays
                    .directions
                    .iter()
                    .enumerate()
                    .filter_map(|(ray, &d)| {
                        let start =
                            map.table_walk(&tables.columns, ceiling_m, origin, d, max_range_m)?;
                        Some((ray, start, horizontal_share(d)))
                    })
                    .collect();
                assert_eq!(
                    lanes.len(),
                    alone.len(),
                    "origin {origin}, ceiling {ceiling_m}"
                );
                for (a, b) in lanes.iter().zip(&alone) {
                    assert_eq!(start_bits(a), start_bits(b), "origin {origin}, ray {}", b.0);
                }
                compared += directions.len();
                started += alone.len();
            }
        }
        // Most rays start, and many do not.
        assert!(
            started > compared / 5 && started < compared * 9 / 10,
            "{started} of {compared}"
        );
    }

    #[test]
    fn one_walk_at_several_rates_equals_a_walk_per_rate_bit_for_bit() {
        let map = map_with_a_wall();
        let config = GainConfig::default();
        // Bundles over the wall and beyond it, whose rays cross unknown space before they end in it.
        let fans: Vec<ViewRays> = [(-0.2, 0.84), (0.0, 0.88), (0.2, 0.95)]
            .iter()
            .map(|&(x, y)| rays_looking_down(x, y))
            .collect();
        let views: Vec<&ViewRays> = fans.iter().collect();
        let rates = [0.0, 15.0, 40.0];
        let together = score_views_at_rates(&map, &views, &config, true, rates);
        let main: Vec<ViewScore> = together.iter().map(|(score, _)| score.clone()).collect();
        assert_eq!(main, score_views(&map, &views, &config, true));
        for (k, &hidden_surface_per_m) in rates.iter().enumerate() {
            let rate = GainConfig {
                hidden_surface_per_m,
                ..config.clone()
            };
            let alone = score_views(&map, &views, &rate, false);
            for ((_, at_rates), alone) in together.iter().zip(&alone) {
                assert!(
                    alone.revealed > 0.0,
                    "every view sees unknown space: {alone:?} at {hidden_surface_per_m}"
                );
                assert_eq!(
                    at_rates[k].to_bits(),
                    alone.revealed.to_bits(),
                    "rate {hidden_surface_per_m}"
                );
            }
        }
    }

    #[test]
    fn a_view_of_a_fully_known_map_gains_nothing() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        observe_region(&mut map, |_, _| Some(0.0));
        let score = score_view(
            &map,
            &rays_looking_down(0.0, 0.7),
            &GainConfig::default(),
            true,
        );
        assert_eq!(score.revealed, 0.0);
        assert_eq!(score.rse, 0.0);
        assert!(score.covered.is_empty());
    }

    #[test]
    fn a_view_onto_unknown_space_behind_an_object_beats_a_view_of_free_board() {
        let map = map_with_a_wall();
        // Both bundles land about 10 cm further into the shelf: at y = 0.98 (unknown, behind the wall of columns)
        // and y = 0.75 (free board).
        let behind = score_view(
            &map,
            &rays_looking_down(0.0, 0.88),
            &GainConfig::default(),
            true,
        );
        let board = score_view(
            &map,
            &rays_looking_down(0.0, 0.65),
            &GainConfig::default(),
            true,
        );
        assert!(behind.revealed > board.revealed, "{behind:?} {board:?}");
        assert!(!behind.covered.is_empty());
        assert_eq!(board.revealed, 0.0);
    }

    #[test]
    fn a_ray_reveals_the_area_it_covers_so_twice_as_far_reveals_four_times_the_cells() {
        // A bundle of the default fan's rays, nearly straight down onto a board that is unknown everywhere, from
        // 0.335 m and from twice as high above it: each ray's footprint grows with the square of its length.
        let pose = ToolTipPose {
            x_m: 0.0,
            y_m: 0.6,
            z_m: 1.2,
            yaw_deg: 0.0,
            pitch_deg: 10.0,
        };
        let fan = ViewRays::new(
            &vpush_sim::CameraConfig::default(),
            &pose,
            &GainConfig::default(),
        )
        .expect("rays");
        let map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let from_height = |z: f32| {
            let mut rays = rays_looking_down(0.0, 0.75);
            rays.origin.z = z;
            rays.solid_angle_sr = fan.solid_angle_sr;
            score_view(&map, &rays, &GainConfig::default(), false).revealed
        };
        let (near, far) = (from_height(1.25), from_height(1.585));
        let ratio = far / near;
        // Under the former bound of 100 cells per ray both bundles revealed the same (every ray was clipped).
        assert!((3.5..4.5).contains(&ratio), "near {near}, far {far}");
    }
}
