//! Objects from the map: the cells of each object label form one cluster (labels come from the depth camera's
//! segmentation, here the renderer's); a map without labels is clustered by connectivity of its occupied cells
//! above the board. Each cluster has its centre, footprint, top, an oriented box from the principal axes of
//! its cells, and the share of that box the map has seen.

use serde::{Deserialize, Serialize};
use vpush_map::{CellState, OccupancyHeightMap};
use vpush_sim::FIRST_OBJECT_LABEL;

/// How a cluster was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectSource {
    /// The cells of one object label.
    Label,
    /// A connected component of occupied cells.
    Connectivity,
}

/// A rectangle in the board plane: its centre, the direction of its long side, and its half sides.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrientedBox {
    /// Centre, world x and y, metres.
    pub centre_m: [f32; 2],
    /// Direction of the long side from world +x, radians, in (-pi/2, pi/2].
    pub major_axis_rad: f32,
    /// Half the long side and half the short side, metres.
    pub half_extents_m: [f32; 2],
}

/// One object of the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapObject {
    /// Its label, when it came from the label layer.
    pub label: Option<u16>,
    /// How it was found.
    pub source: ObjectSource,
    /// Occupied cells in the cluster.
    pub cells: usize,
    /// Mean of the cells' centres, world x and y, metres.
    pub centre_m: [f32; 2],
    /// Area of the cells, square metres.
    pub footprint_m2: f32,
    /// Highest observed top above the board, metres.
    pub height_m: f32,
    /// The oriented box of the cells (principal axes; sides from the extreme cells, plus half a cell).
    pub obb: OrientedBox,
    /// Cells seen over the cells the box covers (at most 1): how much of the object's top the map has.
    pub observed_share: f32,
    /// The cluster's width across direction `k * 180 / WIDTH_DIRECTIONS` degrees from world +x, metres: what
    /// fingers closing along that direction must span (a can is as wide every way; its box is not).
    pub widths_m: Vec<f32>,
}

/// Directions over a half turn at which a cluster's width is kept.
pub const WIDTH_DIRECTIONS: usize = 36;

impl MapObject {
    /// The width across a direction (radians from world +x), from the nearest kept direction.
    pub fn width_across(&self, angle_rad: f32) -> f32 {
        let step = std::f32::consts::PI / WIDTH_DIRECTIONS as f32;
        let k =
            (angle_rad.rem_euclid(std::f32::consts::PI) / step).round() as usize % WIDTH_DIRECTIONS;
        self.widths_m.get(k).copied().unwrap_or(f32::INFINITY)
    }
}

/// The objects of a map: by label when the map has object labels, else by connectivity of occupied cells at
/// least `min_height_m` above the board; clusters of fewer than `min_cells` cells are left out.
pub fn find_objects(
    map: &OccupancyHeightMap,
    min_height_m: f32,
    min_cells: usize,
) -> Vec<MapObject> {
    let n = map.grid().cell_count();
    let occupied =
        |i: usize| map.state_at(i) == CellState::Occupied && map.height_m()[i] >= min_height_m;
    let labelled = (0..n).any(|i| occupied(i) && map.labels()[i] >= FIRST_OBJECT_LABEL);
    let mut clusters: Vec<(Option<u16>, Vec<usize>)> = Vec::new();
    if labelled {
        let mut by_label: std::collections::BTreeMap<u16, Vec<usize>> = Default::default();
        for i in (0..n).filter(|&i| occupied(i)) {
            let label = map.labels()[i];
            if label >= FIRST_OBJECT_LABEL {
                by_label.entry(label).or_default().push(i);
            }
        }
        clusters.extend(by_label.into_iter().map(|(l, c)| (Some(l), c)));
    } else {
        clusters.extend(connected(map, &occupied).into_iter().map(|c| (None, c)));
    }
    let source = if labelled {
        ObjectSource::Label
    } else {
        ObjectSource::Connectivity
    };
    clusters
        .into_iter()
        .filter(|(_, cells)| cells.len() >= min_cells.max(1))
        .map(|(label, cells)| describe(map, label, source, &cells))
        .collect()
}

/// Connected components (8-neighbourhood) of the cells `keep` accepts.
fn connected(map: &OccupancyHeightMap, keep: &dyn Fn(usize) -> bool) -> Vec<Vec<usize>> {
    let g = map.grid();
    let mut seen = vec![false; g.cell_count()];
    let mut out = Vec::new();
    for start in 0..g.cell_count() {
        if seen[start] || !keep(start) {
            continue;
        }
        seen[start] = true;
        let mut stack = vec![start];
        let mut cells = Vec::new();
        while let Some(i) = stack.pop() {
            cells.push(i);
            let (row, col) = ((i / g.cols) as i64, (i % g.cols) as i64);
            for (dr, dc) in [
                (-1, -1),
                (-1, 0),
                (-1, 1),
                (0, -1),
                (0, 1),
                (1, -1),
                (1, 0),
                (1, 1),
            ] {
                let (r, c) = (row + dr, col + dc);
                if r < 0 || c < 0 || r >= g.rows as i64 || c >= g.cols as i64 {
                    continue;
                }
                let j = g.index(r as usize, c as usize);
                if !seen[j] && keep(j) {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        out.push(cells);
    }
    out
}

/// Centre, top, principal axes and box of a cluster.
fn describe(
    map: &OccupancyHeightMap,
    label: Option<u16>,
    source: ObjectSource,
    cells: &[usize],
) -> MapObject {
    let g = map.grid();
    let centres: Vec<[f64; 2]> = cells
        .iter()
        .map(|&i| {
            let c = g.cell_centre(i / g.cols, i % g.cols);
            [f64::from(c[0]), f64::from(c[1])]
        })
        .collect();
    let count = centres.len() as f64;
    let mean = [
        centres.iter().map(|c| c[0]).sum::<f64>() / count,
        centres.iter().map(|c| c[1]).sum::<f64>() / count,
    ];
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for c in &centres {
        let (dx, dy) = (c[0] - mean[0], c[1] - mean[1]);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    // The major axis of the 2 x 2 covariance.
    let mut angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let axis = |a: f64| [a.cos(), a.sin()];
    let extent = |dir: [f64; 2]| {
        let along: Vec<f64> = centres
            .iter()
            .map(|c| (c[0] - mean[0]) * dir[0] + (c[1] - mean[1]) * dir[1])
            .collect();
        let lo = along.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = along.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let half_cell = 0.5 * f64::from(g.cell_size_m);
    let (a, b) = (axis(angle), axis(angle + std::f64::consts::FRAC_PI_2));
    let (a_lo, a_hi) = extent(a);
    let (b_lo, b_hi) = extent(b);
    let (mid_a, mid_b) = (0.5 * (a_lo + a_hi), 0.5 * (b_lo + b_hi));
    let box_centre = [
        mean[0] + mid_a * a[0] + mid_b * b[0],
        mean[1] + mid_a * a[1] + mid_b * b[1],
    ];
    let (mut long, mut short) = (
        0.5 * (a_hi - a_lo) + half_cell,
        0.5 * (b_hi - b_lo) + half_cell,
    );
    if short > long {
        std::mem::swap(&mut long, &mut short);
        angle += std::f64::consts::FRAC_PI_2;
    }
    let cell_area = f64::from(g.cell_size_m).powi(2);
    let box_cells = (4.0 * long * short / cell_area).max(1.0);
    let mut major = angle.rem_euclid(std::f64::consts::PI);
    if major > std::f64::consts::FRAC_PI_2 {
        major -= std::f64::consts::PI;
    }
    let widths_m = (0..WIDTH_DIRECTIONS)
        .map(|k| {
            let a = k as f64 * std::f64::consts::PI / WIDTH_DIRECTIONS as f64;
            let (lo, hi) = extent(axis(a));
            (hi - lo + 2.0 * half_cell) as f32
        })
        .collect();
    MapObject {
        widths_m,
        label,
        source,
        cells: cells.len(),
        centre_m: [mean[0] as f32, mean[1] as f32],
        footprint_m2: (count * cell_area) as f32,
        height_m: cells.iter().map(|&i| map.height_m()[i]).fold(0.0, f32::max),
        obb: OrientedBox {
            centre_m: [box_centre[0] as f32, box_centre[1] as f32],
            major_axis_rad: major as f32,
            half_extents_m: [long as f32, short as f32],
        },
        observed_share: (count / box_cells).min(1.0) as f32,
    }
}
