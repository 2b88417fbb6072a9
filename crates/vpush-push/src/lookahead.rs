//! Looking one push ahead: the map as it would be after each proposed push, and what the views would then see
//! that they cannot see now. The push scorer that uncovers by planning rather than by learning.
//!
//! Why: a push uncovers what its object hid from the cameras. Which cells those are follows from geometry the
//! map already holds (the object's cells, the cameras, the unknown space behind), and the push network,
//! trained on a 32 cm crop, predicts it no better than a random choice on scenes it has not seen. So the
//! forecast moves the pushed object's cells along the push in a copy of the map, as a bulldozer: objects it
//! runs into are carried along for the rest of the push. The cells left become free board, the cells reached
//! carry the objects' heights. Then, for a lattice of unknown board points around the moved objects, it
//! compares the chance that at least one view sees the point before and after, with the ray model of the
//! view planners (unknown space hides a surface at `eval.gain.hidden_surface_per_m`). The views are the 3P
//! views and the episode's so far: the views the push labels look again from. Unknown cells an object moves
//! onto count as seen (its top is). The forecast assumes rigid translation by the push length; turning,
//! stalls and slides are what it does not know, and what the push network's learned utility adds in the
//! `learned+lookahead` blend.

use std::collections::BTreeMap;

use glam::{Affine3A, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vpush_core::setting::check_positive;
use vpush_map::{
    CellRecord, CellRect, ColumnTable, GridGeometry, OccupancyHeightMap, PinholeIntrinsics, RayEnd,
    UnknownRun, LABEL_NONE,
};
use vpush_sim::{CameraConfig, ToolTipPose};
use vpush_views::GainConfig;

use crate::{best_value, PushContext, PushError, PushProposal, PushScorer, PushUtility, PushValue};

/// Optical depth of unknown space past which a ray counts as stopped: a chance of exp(-7) < 0.1 % to get through.
const MAX_OPTICAL_DEPTH: f32 = 7.0;

/// How far the forecast looks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LookaheadConfig {
    /// Spacing of the lattice of board points whose visibility is forecast, metres.
    pub sample_spacing_m: f32,
    /// Board points farther than this from the pushed object's cells (before or after the push) are taken as
    /// unaffected, metres.
    pub reach_m: f32,
    /// Weight of the push network's learned utility beside the forecast's in the `learned+lookahead` blend: the
    /// network knows which pushes stall, slide or move little, which the rigid forecast does not.
    pub learned_weight: f32,
    /// The scorer declines to push (and the pipeline stops pushing) when no proposal is forecast to uncover
    /// this fraction of the evaluation region: the pipeline's own rule (`push.pipeline.tau_push`) stops only
    /// after a push that uncovered too little, and its displacement is then spent. Chosen for 5 cm pushes;
    /// lower it in proportion for shorter ones.
    pub min_forecast_gain: f32,
    /// Objects the pushed object runs into are carried along (a chain); without, only the pushed object moves.
    pub chains: bool,
    /// Look from the episode's views so far as well as the 3P views (the views the push labels look again
    /// from).
    pub episode_views: bool,
    /// Also weigh every proposal pushed only these fractions of its length (each in (0, 1), at most 4): the
    /// scorer then chooses how far to push as well as where, by the same utility, so a shorter push that
    /// uncovers as much wins by moving less. Empty: the proposals' own length only.
    pub shorten_to: Vec<f32>,
}

impl Default for LookaheadConfig {
    fn default() -> Self {
        // 1 cm: an object's shadow a few centimetres wide gets several points; 30 cm is the deepest shadow a
        // 10 cm tall object casts toward the back of a 40 cm board from the 3P views. A forecast gain of 1 %
        // (tau_push): on 50 development scenes after `learned` it kept the entropy reduction (46.5 against
        // 46.9 %) for 9 % less displacement; 2 % lost 9 points. It is a threshold for 5 cm pushes: at 2 cm it
        // stops the pushing too early (docs/pushing.md), and shorter pushes want it lower.
        Self {
            sample_spacing_m: 0.01,
            reach_m: 0.3,
            learned_weight: 1.0,
            min_forecast_gain: 0.01,
            chains: true,
            episode_views: true,
            shorten_to: Vec::new(),
        }
    }
}

impl LookaheadConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), PushError> {
        check_positive(
            "push.lookahead.sample_spacing_m",
            self.sample_spacing_m,
            0.5,
        )?;
        check_positive("push.lookahead.reach_m", self.reach_m, 5.0)?;
        vpush_core::setting::check(
            "push.lookahead.learned_weight",
            self.learned_weight,
            0.0,
            1e3,
        )?;
        vpush_core::setting::check(
            "push.lookahead.min_forecast_gain",
            self.min_forecast_gain,
            0.0,
            1.0,
        )?;
        let key = "push.lookahead.shorten_to";
        if self.shorten_to.len() > 4 {
            return Err(vpush_core::SettingError::new(
                key,
                format!("{key} has {} fractions: at most 4", self.shorten_to.len()),
            )
            .into());
        }
        for (i, &f) in self.shorten_to.iter().enumerate() {
            if !(f > 0.0 && f < 1.0) {
                let name = format!("{key}[{i}]");
                let message =
                    format!("{name} = {f}: a fraction of the proposal's length lies in (0, 1)");
                return Err(vpush_core::SettingError::new(name, message).into());
            }
        }
        Ok(())
    }
}

/// What the forecast expects of one push.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PushForecast {
    /// Expected unknown cells of the evaluation region the looking views would then see.
    pub revealed_cells: f32,
    /// The same as a fraction of the evaluation region: the expected reduction of h(M).
    pub entropy_gain: f32,
    /// Expected summed displacement: how far the pushed object and every object it runs into move, metres.
    pub displacement_m: f32,
    /// `entropy_gain` less the displacement at `push.utility`'s weight.
    pub utility: f32,
}

/// One view the forecast looks from.
#[derive(Clone, Debug)]
struct LookFrom {
    origin: Vec3,
    camera_from_world: Affine3A,
    intrinsics: PinholeIntrinsics,
    near_m: f32,
    far_m: f32,
}

impl LookFrom {
    /// Whether the view's image holds a world point within its depth range.
    fn sees_in_frustum(&self, point: Vec3) -> bool {
        let p = self.camera_from_world.transform_point3(point);
        if !(p.z >= self.near_m && p.z <= self.far_m) {
            return false;
        }
        let k = &self.intrinsics;
        k.project(p)
            .is_some_and(|[u, v]| u >= 0.0 && v >= 0.0 && u < k.width as f32 && v < k.height as f32)
    }
}

/// The one-push-ahead scorer: chooses the proposal of the highest forecast utility.
#[derive(Clone, Debug)]
pub struct LookaheadPushScorer {
    config: LookaheadConfig,
    utility: PushUtility,
    hidden_surface_per_m: f32,
    ceiling_m: f32,
    camera: CameraConfig,
    intrinsics: PinholeIntrinsics,
    views: Vec<LookFrom>,
    /// The largest forecast gain of the last proposals valued.
    best_forecast_gain: f32,
}

/// The lattice of board points over the evaluation region and their visibility from each view now.
struct Lattice {
    /// Cell index of each point.
    cells: Vec<usize>,
    /// World xy of each point.
    points_m: Vec<[f32; 2]>,
    /// Points per lattice row.
    cols: usize,
    /// Lattice origin (first point), world xy, and spacing, metres.
    origin_m: [f32; 2],
    spacing_m: f32,
    /// Per point and view: visibility now; NaN where the point is known (not forecast), negative where the
    /// view's image does not hold it.
    visibility: Vec<f32>,
}

/// One object the forecast moves: by `offset` cells (rows, columns), `distance_m` along the push.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ObjectMove {
    label: u16,
    offset: (i64, i64),
    distance_m: f32,
}

impl LookaheadPushScorer {
    /// A scorer that looks from `views` (typically the setup's 3P views) with `camera`; the ray model is the
    /// view planners' (`gain`), the trade-off `utility`'s.
    pub fn new(
        config: LookaheadConfig,
        utility: PushUtility,
        gain: &GainConfig,
        camera: &CameraConfig,
        views: &[ToolTipPose],
    ) -> Result<Self, PushError> {
        config.validate()?;
        utility.validate()?;
        if views.is_empty() {
            return Err(PushError::Scorer(
                "the lookahead scorer needs at least one view to look from".into(),
            ));
        }
        let mut scorer = Self {
            config,
            utility,
            hidden_surface_per_m: gain.hidden_surface_per_m,
            ceiling_m: gain.unknown_column_height_m,
            camera: camera.clone(),
            intrinsics: camera.intrinsics()?,
            views: Vec::new(),
            best_forecast_gain: f32::INFINITY,
        };
        scorer.views = views
            .iter()
            .map(|pose| scorer.look_from(pose))
            .collect::<Result<Vec<_>, PushError>>()?;
        Ok(scorer)
    }

    /// The camera at a tool-tip pose.
    fn look_from(&self, pose: &ToolTipPose) -> Result<LookFrom, PushError> {
        let world_from_camera = self.camera.world_from_camera(pose)?;
        Ok(LookFrom {
            origin: world_from_camera.translation.into(),
            camera_from_world: world_from_camera.inverse(),
            intrinsics: self.intrinsics,
            near_m: self.camera.near_m,
            far_m: self.camera.far_m,
        })
    }

    /// The forecast of every proposal on a map, in proposal order, looking from the scorer's views and
    /// `more_views` (the episode's).
    pub fn forecast(
        &self,
        map: &OccupancyHeightMap,
        proposals: &[PushProposal],
        more_views: &[ToolTipPose],
    ) -> Result<Vec<PushForecast>, PushError> {
        let mut views = self.views.clone();
        for pose in more_views {
            views.push(self.look_from(pose)?);
        }
        let table = ColumnTable::new(map);
        let lattice = self.lattice(map, &table, &views);
        let objects = object_cells(map);
        let region_cells = map.evaluation_region().cell_count().max(1) as f32;
        // The forecast moves the whole object, so proposals that differ only in where the gripper touches it
        // share one: forecast each distinct (object, direction, length) once.
        let key = |p: &PushProposal| {
            (
                p.object_label,
                p.direction_rad.to_bits(),
                p.length_m.to_bits(),
            )
        };
        let mut distinct: BTreeMap<(u16, u32, u32), usize> = BTreeMap::new();
        let mut firsts = Vec::new();
        for (i, p) in proposals.iter().enumerate() {
            distinct.entry(key(p)).or_insert_with(|| {
                firsts.push(i);
                firsts.len() - 1
            });
        }
        // A scratch copy of the map per chunk, not per push (a copy is a few megabytes); four chunks per
        // thread so that the threads stay busy when one push's forecast takes longer.
        let chunk = firsts
            .len()
            .div_ceil(4 * rayon::current_num_threads().max(1))
            .max(1);
        let forecasts: Vec<PushForecast> = firsts
            .par_chunks(chunk)
            .flat_map_iter(|chunk| {
                let mut scratch = (map.clone(), table.clone());
                chunk
                    .iter()
                    .map(|&i| {
                        let proposal = &proposals[i];
                        let (revealed_cells, displacement_m) = self.forecast_one(
                            map,
                            &mut scratch,
                            &lattice,
                            &views,
                            &objects,
                            proposal,
                        );
                        let entropy_gain = revealed_cells / region_cells;
                        PushForecast {
                            revealed_cells,
                            entropy_gain,
                            displacement_m,
                            utility: entropy_gain
                                - self.utility.displacement_weight_per_m * displacement_m,
                        }
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        Ok(proposals
            .iter()
            .map(|p| forecasts[distinct[&key(p)]])
            .collect())
    }

    /// The lattice over the evaluation region, with every unknown point's visibility from each view now.
    fn lattice(
        &self,
        map: &OccupancyHeightMap,
        table: &ColumnTable,
        views: &[LookFrom],
    ) -> Lattice {
        let g = map.grid();
        let region = map.evaluation_region();
        let [x0, y0] = g.cell_centre(region.row_begin, region.col_begin);
        let [x1, y1] = g.cell_centre(region.row_end - 1, region.col_end - 1);
        let s = self.config.sample_spacing_m;
        let cols = ((x1 - x0) / s).floor() as usize + 1;
        let rows = ((y1 - y0) / s).floor() as usize + 1;
        let mut cells = Vec::with_capacity(rows * cols);
        let mut points_m = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = (x0 + c as f32 * s, y0 + r as f32 * s);
                let (row, col) = g
                    .cell_of(x, y)
                    .unwrap_or((region.row_begin, region.col_begin));
                cells.push(g.index(row, col));
                points_m.push([x, y]);
            }
        }
        let v = views.len();
        let visibility: Vec<f32> = cells
            .par_iter()
            .zip(&points_m)
            .flat_map_iter(|(&cell, &point)| {
                let known = !map.counts_as_unknown(cell);
                views.iter().map(move |view| {
                    if known {
                        f32::NAN
                    } else {
                        self.visibility_now(map, table, view, point, cell)
                    }
                })
            })
            .collect();
        debug_assert_eq!(visibility.len(), cells.len() * v);
        Lattice {
            cells,
            points_m,
            cols,
            origin_m: [x0, y0],
            spacing_m: s,
            visibility,
        }
    }

    /// Visibility of a board point from a view, or -1 where the view's image does not hold it.
    fn visibility_now(
        &self,
        map: &OccupancyHeightMap,
        table: &ColumnTable,
        view: &LookFrom,
        point_m: [f32; 2],
        cell: usize,
    ) -> f32 {
        let target = board_target(map, point_m);
        if !view.sees_in_frustum(target) {
            return -1.0;
        }
        self.visibility(map, table, view.origin, target, cell)
    }

    /// The chance that a ray from `origin` reaches the board at `target` (in `cell`): zero when it ends on the
    /// board or a known column before, else the product over the unknown cells it crosses of their chance of
    /// hiding nothing. `table` is `map`'s (the walk reads the cells' kinds from it, as the view planners do).
    fn visibility(
        &self,
        map: &OccupancyHeightMap,
        table: &ColumnTable,
        origin: Vec3,
        target: Vec3,
        cell: usize,
    ) -> f32 {
        let direction = target - origin;
        let distance = direction.length();
        let horizontal = direction.truncate().length() / distance.max(1e-9);
        let g = map.grid();
        let mut optical_depth = 0.0f32;
        let (end, _) = map.march_ray_through(
            table,
            self.ceiling_m,
            origin,
            direction,
            distance + 3.0 * g.cell_size_m,
            |run| {
                if let UnknownRun::Cell { index, length_m } = run {
                    if index != cell {
                        optical_depth += self.hidden_surface_per_m * length_m * horizontal;
                    }
                }
            },
        );
        // Past an optical depth of 7 the point is seen with a chance under 0.1 %: it counts as unseen.
        if optical_depth >= MAX_OPTICAL_DEPTH {
            return 0.0;
        }
        let near_target = |end: usize| {
            let (r0, c0) = (end / g.cols, end % g.cols);
            let (r1, c1) = (cell / g.cols, cell % g.cols);
            r0.abs_diff(r1) <= 2 && c0.abs_diff(c1) <= 2
        };
        match end {
            RayEnd::Board(end) if near_target(end) => (-optical_depth).exp(),
            _ => 0.0,
        }
    }

    /// The revealed cells of one push and the summed distance its objects move, metres. `scratch` is a copy of
    /// `map` and its column table, edited for the forecast and restored before it returns.
    fn forecast_one(
        &self,
        map: &OccupancyHeightMap,
        (scratch, scratch_table): &mut (OccupancyHeightMap, ColumnTable),
        lattice: &Lattice,
        views: &[LookFrom],
        objects: &BTreeMap<u16, Vec<usize>>,
        proposal: &PushProposal,
    ) -> (f32, f32) {
        if !objects.contains_key(&proposal.object_label) {
            return (0.0, 0.0);
        }
        let g = map.grid();
        let moves = bulldoze(map, objects, proposal, self.config.chains);
        let edit = move_objects(map, scratch, objects, &moves);
        for &(index, _) in &edit.saved {
            scratch_table.refresh(scratch, index);
        }
        let cell_m = g.cell_size_m;
        let per_point = (lattice.spacing_m / cell_m).powi(2);
        let mut revealed = edit.covered_unknown as f32;
        let [xa, ya, xb, yb] = edit.bounds_m;
        let reach = self.config.reach_m;
        let s = lattice.spacing_m;
        let col_of = |x: f32| ((x - lattice.origin_m[0]) / s).clamp(0.0, lattice.cols as f32);
        let rows = lattice.cells.len() / lattice.cols.max(1);
        let row_of = |y: f32| ((y - lattice.origin_m[1]) / s).clamp(0.0, rows as f32);
        let (c0, c1) = (
            col_of(xa - reach) as usize,
            col_of(xb + reach).ceil() as usize,
        );
        let (r0, r1) = (
            row_of(ya - reach) as usize,
            row_of(yb + reach).ceil() as usize,
        );
        let v = views.len();
        for r in r0..r1.min(rows) {
            for c in c0..c1.min(lattice.cols) {
                let k = r * lattice.cols + c;
                let now = &lattice.visibility[k * v..(k + 1) * v];
                if now[0].is_nan() || !scratch.counts_as_unknown(lattice.cells[k]) {
                    continue;
                }
                let point = lattice.points_m[k];
                let (mut hidden_now, mut hidden_after) = (1.0f32, 1.0f32);
                for (view, &vis_now) in views.iter().zip(now) {
                    if vis_now < 0.0 {
                        continue;
                    }
                    let vis_after = if segment_meets_box(view.origin, point, edit.bounds_m) {
                        let target = board_target(map, point);
                        self.visibility(
                            scratch,
                            scratch_table,
                            view.origin,
                            target,
                            lattice.cells[k],
                        )
                    } else {
                        vis_now
                    };
                    hidden_now *= 1.0 - vis_now;
                    hidden_after *= 1.0 - vis_after;
                }
                // The views have looked already: a push cannot make a point less seen than it is.
                revealed += (hidden_now - hidden_after).max(0.0) * per_point;
            }
        }
        for &(index, record) in edit.saved.iter().rev() {
            scratch.set_cell_record(index, record);
        }
        for &(index, _) in &edit.saved {
            scratch_table.refresh(scratch, index);
        }
        let moved_m = moves.iter().map(|m| m.distance_m).sum();
        (revealed, moved_m)
    }
}

/// What moving objects' cells did to the scratch map.
struct MapEdit {
    /// Cells overwritten and their records before, in the order of writing.
    saved: Vec<(usize, CellRecord)>,
    /// Unknown cells the objects now stand on.
    covered_unknown: usize,
    /// World box of the cells before and after: x min, y min, x max, y max.
    bounds_m: [f32; 4],
}

/// The push as a bulldozer: the pushed object advances a cell at a time along the push; an object whose cells
/// it reaches is carried along from there for the rest of the push, and so on down the chain. Objects are
/// their mapped cells; what is hidden of them is not there to collide with, so chains into unknown space are
/// missed.
fn bulldoze(
    map: &OccupancyHeightMap,
    objects: &BTreeMap<u16, Vec<usize>>,
    proposal: &PushProposal,
    chains: bool,
) -> Vec<ObjectMove> {
    let g = map.grid();
    let [dx, dy] = proposal.direction();
    let steps = (proposal.length_m / g.cell_size_m).round().max(1.0) as i64;
    let offset_after = |k: i64| {
        let d = k as f32 * proposal.length_m / steps as f32 / g.cell_size_m;
        ((dy * d).round() as i64, (dx * d).round() as i64)
    };
    // (label, the step it started moving at)
    let mut moving: Vec<(u16, i64)> = vec![(proposal.object_label, 0)];
    for step in (1..=steps).filter(|_| chains) {
        let mut joined = Vec::new();
        for &(label, start) in &moving {
            let (dr, dc) = offset_after(step - start);
            for &i in &objects[&label] {
                let Some(j) = shifted(g, i, (dr, dc)) else {
                    continue;
                };
                let other = map.labels()[j];
                // Cheapest tests first: most cells land on the moving objects' own cells or on board.
                if other != LABEL_NONE
                    && !moving.iter().any(|&(l, _)| l == other)
                    && !joined.contains(&other)
                    && is_occupied(map, j)
                    && objects.contains_key(&other)
                {
                    joined.push(other);
                }
            }
        }
        moving.extend(joined.into_iter().map(|l| (l, step)));
    }
    moving
        .into_iter()
        .map(|(label, start)| ObjectMove {
            label,
            offset: offset_after(steps - start),
            distance_m: proposal.length_m * (steps - start) as f32 / steps as f32,
        })
        .collect()
}

/// Moves objects' cells by their offsets in the scratch copy of `map`: the cells left become free board, the
/// cells reached carry the objects' heights.
fn move_objects(
    map: &OccupancyHeightMap,
    scratch: &mut OccupancyHeightMap,
    objects: &BTreeMap<u16, Vec<usize>>,
    moves: &[ObjectMove],
) -> MapEdit {
    let g = map.grid();
    let config = map.config();
    let free = CellRecord {
        log_odds: config.log_odds_min,
        observations: 1,
        height_m: 0.0,
        label: LABEL_NONE,
    };
    let mut saved = Vec::new();
    let mut bounds = [
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    ];
    let mut grow = |row: usize, col: usize| {
        let [x, y] = g.cell_centre(row, col);
        let h = 0.5 * g.cell_size_m;
        bounds = [
            bounds[0].min(x - h),
            bounds[1].min(y - h),
            bounds[2].max(x + h),
            bounds[3].max(y + h),
        ];
    };
    for m in moves {
        for &i in &objects[&m.label] {
            saved.push((i, scratch.cell_record(i)));
            scratch.set_cell_record(i, free);
            grow(i / g.cols, i % g.cols);
        }
    }
    let mut covered_unknown = 0;
    for m in moves {
        for &i in &objects[&m.label] {
            let Some(j) = shifted(g, i, m.offset) else {
                continue;
            };
            if map.counts_as_unknown(j) && scratch.counts_as_unknown(j) {
                covered_unknown += 1;
            }
            saved.push((j, scratch.cell_record(j)));
            scratch.set_cell_record(
                j,
                CellRecord {
                    log_odds: config.log_odds_max,
                    observations: 1,
                    height_m: map.cell_record(i).height_m,
                    label: m.label,
                },
            );
            grow(j / g.cols, j % g.cols);
        }
    }
    MapEdit {
        saved,
        covered_unknown,
        bounds_m: bounds,
    }
}

/// The board point a visibility ray aims at: 1 mm above the board, so that it ends on the board in its cell.
fn board_target(map: &OccupancyHeightMap, point_m: [f32; 2]) -> Vec3 {
    Vec3::new(point_m[0], point_m[1], map.config().board_top_z_m + 1e-3)
}

/// The cell `offset` (rows, columns) away from cell `index`, if it is in the grid.
fn shifted(g: &GridGeometry, index: usize, offset: (i64, i64)) -> Option<usize> {
    let row = (index / g.cols) as i64 + offset.0;
    let col = (index % g.cols) as i64 + offset.1;
    let inside = (0..g.rows as i64).contains(&row) && (0..g.cols as i64).contains(&col);
    inside.then(|| g.index(row as usize, col as usize))
}

fn is_occupied(map: &OccupancyHeightMap, index: usize) -> bool {
    map.state_at(index) == vpush_map::CellState::Occupied
}

/// The occupied cells of each labelled object in the evaluation region.
fn object_cells(map: &OccupancyHeightMap) -> BTreeMap<u16, Vec<usize>> {
    let g = map.grid();
    let CellRect {
        row_begin,
        row_end,
        col_begin,
        col_end,
    } = map.evaluation_region();
    let mut objects: BTreeMap<u16, Vec<usize>> = BTreeMap::new();
    for row in row_begin..row_end {
        for col in col_begin..col_end {
            let i = g.index(row, col);
            let label = map.labels()[i];
            if label != LABEL_NONE && is_occupied(map, i) {
                objects.entry(label).or_default().push(i);
            }
        }
    }
    objects
}

/// Whether the horizontal segment from a camera to a board point crosses a box (x min, y min, x max, y max):
/// only such rays can see differently after the push.
fn segment_meets_box(origin: Vec3, point_m: [f32; 2], bounds_m: [f32; 4]) -> bool {
    let (ox, oy) = (origin.x, origin.y);
    let (dx, dy) = (point_m[0] - ox, point_m[1] - oy);
    let (mut t0, mut t1) = (0.0f32, 1.0f32);
    for (o, d, lo, hi) in [
        (ox, dx, bounds_m[0], bounds_m[2]),
        (oy, dy, bounds_m[1], bounds_m[3]),
    ] {
        if d.abs() < 1e-12 {
            if o < lo || o > hi {
                return false;
            }
            continue;
        }
        let (a, b) = ((lo - o) / d, (hi - o) / d);
        let (a, b) = if a < b { (a, b) } else { (b, a) };
        t0 = t0.max(a);
        t1 = t1.min(b);
        if t0 > t1 {
            return false;
        }
    }
    true
}

impl PushValue for LookaheadPushScorer {
    fn values(&mut self, context: &PushContext<'_>) -> Result<Vec<f32>, PushError> {
        let episode: &[ToolTipPose] = if self.config.episode_views {
            context.views
        } else {
            &[]
        };
        let forecasts = self.forecast(context.map, context.proposals, episode)?;
        self.best_forecast_gain = forecasts
            .iter()
            .map(|f| f.entropy_gain)
            .fold(f32::NEG_INFINITY, f32::max);
        Ok(forecasts.iter().map(|f| f.utility).collect())
    }

    /// No push is forecast to uncover `push.lookahead.min_forecast_gain` of the region: the push that would
    /// end the pipeline for too little gain is not made.
    fn declines(&self) -> bool {
        self.best_forecast_gain < self.config.min_forecast_gain
    }
}

impl PushScorer for LookaheadPushScorer {
    fn name(&self) -> &str {
        "lookahead"
    }

    fn choose(&mut self, context: &PushContext<'_>) -> Result<Option<usize>, PushError> {
        let values = self.values(context)?;
        if self.declines() {
            return Ok(None);
        }
        best_value(&values).map(Some)
    }

    fn shorter_pushes(&self) -> &[f32] {
        &self.config.shorten_to
    }
}
