//! Push proposals (the paper's sec. III-D): rays cast through the map, just above the board, from three fixed
//! points in front of the shelf to its back; the first occupied cell on each ray is where the gripper could
//! touch an object. Every k-th such start is kept, with each of 8 directions that actually pushes an object.
//!
//! What the reference code got wrong and this does not (docs/reference.md, pushing): shelf walls were candidates,
//! offsets ignored the map's bounds, and pixel-space angles on non-square cells bent the diagonals.

use crate::PushCommand;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use vpush_core::setting::{check, check_each, check_positive};
use vpush_map::{CellState, OccupancyHeightMap, RayEnd};
use vpush_sim::FIRST_OBJECT_LABEL;

use crate::PushError;

/// Where and how pushes are proposed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushProposalConfig {
    /// The points in front of the shelf the rays start from, world (x, y), metres.
    pub origins_m: Vec<[f32; 2]>,
    /// Height of the rays above the board, metres (the gripper pushes just above the board).
    pub ray_height_m: f32,
    /// Rays per origin, spread evenly over the back edge of the board.
    pub rays_per_origin: usize,
    /// Keep every k-th distinct start.
    pub keep_every: usize,
    /// Push directions, evenly spaced over the full turn starting at +x; at most 36 (every 10 degrees): each
    /// direction adds a full set of proposals, and 360 took one scene's push labels 6 minutes.
    pub directions: usize,
    /// How far along a direction an object cell must lie for the push to engage the object, metres.
    pub engage_probe_m: f32,
    /// Push length, metres (the paper: 5 cm; 2, 7 and 10 cm for the ablation).
    pub length_m: f32,
}

impl Default for PushProposalConfig {
    fn default() -> Self {
        Self {
            origins_m: vec![[-0.3, 0.55], [0.0, 0.55], [0.3, 0.55]],
            ray_height_m: 0.015,
            rays_per_origin: 400,
            keep_every: 10,
            directions: 8,
            engage_probe_m: 0.02,
            length_m: 0.05,
        }
    }
}

impl PushProposalConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), PushError> {
        let section = "push.pipeline.proposals";
        check(&format!("{section}.origins_m"), self.origins_m.len(), 1, 64)?;
        for (i, origin) in self.origins_m.iter().enumerate() {
            check_each(&format!("{section}.origins_m[{i}]"), origin, -5.0, 5.0)?;
        }
        check_positive(&format!("{section}.ray_height_m"), self.ray_height_m, 1.0)?;
        check(
            &format!("{section}.rays_per_origin"),
            self.rays_per_origin,
            1,
            100_000,
        )?;
        check(
            &format!("{section}.keep_every"),
            self.keep_every,
            1,
            100_000,
        )?;
        check(&format!("{section}.directions"), self.directions, 1, 36)?;
        check_positive(
            &format!("{section}.engage_probe_m"),
            self.engage_probe_m,
            1.0,
        )?;
        check_positive(&format!("{section}.length_m"), self.length_m, 1.0)?;
        Ok(())
    }
}

/// A push the gripper could make.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushProposal {
    /// Where the gripper first touches the object: the start cell's centre, world (x, y), metres.
    pub start_m: [f32; 2],
    /// The start cell (row, col).
    pub start_cell: [usize; 2],
    /// Push direction in the world xy plane, radians from +x.
    pub direction_rad: f32,
    /// Push length, metres.
    pub length_m: f32,
    /// Label of the object the start cell belongs to (0 where the map has none).
    pub object_label: u16,
}

impl PushProposal {
    /// The unit push direction in world (x, y).
    pub fn direction(&self) -> [f32; 2] {
        [self.direction_rad.cos(), self.direction_rad.sin()]
    }

    /// The push physics executes for this proposal.
    pub fn command(&self) -> PushCommand {
        PushCommand {
            start_m: self.start_m,
            direction_rad: self.direction_rad,
            length_m: self.length_m,
        }
    }
}

/// Every proposal followed by its shorter versions, at each of `fractions` of its length (in that order): the
/// choices of a scorer that also decides how far to push ([`crate::PushScorer::shorter_pushes`]).
pub fn with_shorter_pushes(proposals: Vec<PushProposal>, fractions: &[f32]) -> Vec<PushProposal> {
    if fractions.is_empty() {
        return proposals;
    }
    proposals
        .into_iter()
        .flat_map(|p| {
            std::iter::once(p).chain(fractions.iter().map(move |&f| PushProposal {
                length_m: p.length_m * f,
                ..p
            }))
        })
        .collect()
}

/// The first occupied object cell on each ray, distinct, in ray order.
fn ray_starts(map: &OccupancyHeightMap, config: &PushProposalConfig) -> Vec<usize> {
    let region = map.evaluation_region();
    let board = map.config().board_top_z_m;
    let [x_lo, x_hi] = map.config().evaluation_x_m;
    let back_y = map.config().evaluation_y_m[1];
    let mut seen = vec![false; map.grid().cell_count()];
    let mut starts = Vec::new();
    for origin in &config.origins_m {
        let from = Vec3::new(origin[0], origin[1], board + config.ray_height_m);
        for k in 0..config.rays_per_origin {
            let t = (k as f32 + 0.5) / config.rays_per_origin as f32;
            let to = Vec3::new(x_lo + t * (x_hi - x_lo), back_y, from.z);
            let end = map.march_ray_within(region, f32::INFINITY, from, to - from, 2.0, |_| true);
            if let RayEnd::Column(i) = end {
                // Shelf parts (walls, boards) are never starts, however the map labelled them.
                let label = map.labels()[i];
                let is_shelf = label != 0 && label < FIRST_OBJECT_LABEL;
                if !is_shelf && !seen[i] {
                    seen[i] = true;
                    starts.push(i);
                }
            }
        }
    }
    starts
}

/// The cell at world (x, y), if it is inside the evaluation region.
fn region_cell(map: &OccupancyHeightMap, x: f32, y: f32) -> Option<usize> {
    let (row, col) = map.grid().cell_of(x, y)?;
    map.evaluation_region()
        .contains(row, col)
        .then(|| map.grid().index(row, col))
}

/// Every push worth scoring on a map: starts from the rays, directions that engage an object and leave room
/// for the gripper behind the start: `approach_m` behind it (where the pusher starts its approach,
/// [`PushConfig::approach_m`](crate::PushConfig::approach_m)) must be no known obstacle. An empty board gives no
/// proposals (not an error).
pub fn propose_pushes(
    map: &OccupancyHeightMap,
    config: &PushProposalConfig,
    approach_m: f32,
) -> Result<Vec<PushProposal>, PushError> {
    config.validate()?;
    check_positive("push.pipeline.push.approach_m", approach_m, 1.0)?;
    let grid = map.grid();
    let mut out = Vec::new();
    for (n, &i) in ray_starts(map, config).iter().enumerate() {
        if n % config.keep_every != 0 {
            continue;
        }
        let (row, col) = (i / grid.cols, i % grid.cols);
        let [x, y] = grid.cell_centre(row, col);
        for k in 0..config.directions {
            let angle = std::f32::consts::TAU * k as f32 / config.directions as f32;
            let (dx, dy) = (angle.cos(), angle.sin());
            let ahead = region_cell(
                map,
                x + dx * config.engage_probe_m,
                y + dy * config.engage_probe_m,
            );
            let behind = region_cell(map, x - dx * approach_m, y - dy * approach_m);
            let engages = ahead.is_some_and(|a| map.state_at(a) == CellState::Occupied);
            // The gripper stands behind the start: inside the board, on no known obstacle.
            let room = behind.is_some_and(|b| map.state_at(b) != CellState::Occupied);
            if engages && room {
                out.push(PushProposal {
                    start_m: [x, y],
                    start_cell: [row, col],
                    direction_rad: angle,
                    length_m: config.length_m,
                    object_label: map.labels()[i],
                });
            }
        }
    }
    Ok(out)
}
