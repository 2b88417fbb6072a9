//! How right a map is: its cells against the scene's true map ([`TrueMap`]) over the board interior.
//!
//! A map calls a cell occupied, free, or neither (never observed, or observed but uncertain). Against the truth:
//! - the IoU of occupied cells and of free cells, and their mean (mIoU), over every cell of the interior, where a
//!   cell the map does not call counts as wrong; and the same over the cells the map has observed;
//! - the height error over cells both call occupied (mean absolute and 95th percentile);
//! - the label accuracy over truly occupied cells the map has observed;
//! - the expected calibration error of the occupancy probability over observed cells (10 equal bins), with the
//!   bins themselves for a reliability diagram;
//! - the false-free rate: the share of truly occupied cells the map calls free, the error that lets a robot
//!   drive into an object.

use serde::{Deserialize, Serialize};
use vpush_core::stats::percentile;
use vpush_map::{CellState, OccupancyHeightMap};

use crate::TrueMap;

/// Bins of the calibration error and the reliability diagram.
pub const CALIBRATION_BINS: usize = 10;

/// One bin of the reliability diagram: observed cells whose occupancy probability falls in it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReliabilityBin {
    /// Cells in the bin.
    pub cells: usize,
    /// Their mean occupancy probability.
    pub mean_probability: f64,
    /// The share of them that is truly occupied.
    pub occupied_share: f64,
}

/// A map's accuracy against the truth: the scalars an evaluation records after every view.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapAccuracy {
    /// Cells of the interior.
    pub cells: usize,
    /// Of those, cells the map has observed.
    pub observed_cells: usize,
    /// IoU of occupied cells over the interior (cells the map does not call count as wrong).
    pub occupied_iou: f64,
    /// IoU of free cells over the interior.
    pub free_iou: f64,
    /// Mean of the two.
    pub miou: f64,
    /// The occupied IoU over observed cells only.
    pub occupied_iou_observed: f64,
    /// The free IoU over observed cells only.
    pub free_iou_observed: f64,
    /// Their mean.
    pub miou_observed: f64,
    /// Mean absolute height error over cells both call occupied, metres (0 when there are none).
    pub height_mae_m: f64,
    /// Its 95th percentile, metres.
    pub height_p95_m: f64,
    /// Share of truly occupied, observed cells whose label is right (1 when there are none).
    pub label_accuracy: f64,
    /// Expected calibration error of the occupancy probability over observed cells.
    pub ece: f64,
    /// Share of truly occupied cells the map calls free.
    pub false_free_rate: f64,
}

/// A map's accuracy with the reliability diagram behind its calibration error.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScoredMap {
    /// The scalars.
    #[serde(flatten)]
    pub accuracy: MapAccuracy,
    /// The reliability diagram, [`CALIBRATION_BINS`] equal bins of probability.
    pub reliability: Vec<ReliabilityBin>,
}

/// Intersection and union counts of one class.
#[derive(Default)]
struct Overlap {
    both: usize,
    either: usize,
}

impl Overlap {
    fn add(&mut self, map_says: bool, truth_says: bool) {
        self.both += usize::from(map_says && truth_says);
        self.either += usize::from(map_says || truth_says);
    }

    /// IoU; 1 when neither side has the class (nothing to get wrong).
    fn iou(&self) -> f64 {
        if self.either == 0 {
            1.0
        } else {
            self.both as f64 / self.either as f64
        }
    }
}

/// Scores `map` against `truth` over the truth's evaluation region (the two must share the grid).
pub fn map_accuracy(map: &OccupancyHeightMap, truth: &TrueMap) -> MapAccuracy {
    score_map(map, truth).accuracy
}

/// [`map_accuracy`] with the reliability diagram.
pub fn score_map(map: &OccupancyHeightMap, truth: &TrueMap) -> ScoredMap {
    let region = truth.region();
    let grid = truth.grid();
    let (mut occ, mut free) = (Overlap::default(), Overlap::default());
    let (mut occ_seen, mut free_seen) = (Overlap::default(), Overlap::default());
    let (mut errors, mut labels_right, mut labels_seen) = (Vec::new(), 0usize, 0usize);
    let (mut truly_occupied, mut called_free) = (0usize, 0usize);
    let mut bins = [(0usize, 0.0f64, 0usize); CALIBRATION_BINS];
    let mut cells = 0;
    let mut observed = 0;
    let counts = map.observation_counts();
    for row in region.row_begin..region.row_end {
        for col in region.col_begin..region.col_end {
            let i = grid.index(row, col);
            cells += 1;
            let truth_occupied = truth.is_occupied(i);
            let state = map.state_at(i);
            let (map_occupied, map_free) = (state == CellState::Occupied, state == CellState::Free);
            occ.add(map_occupied, truth_occupied);
            free.add(map_free, !truth_occupied);
            truly_occupied += usize::from(truth_occupied);
            called_free += usize::from(truth_occupied && map_free);
            if counts[i] == 0 {
                continue;
            }
            observed += 1;
            occ_seen.add(map_occupied, truth_occupied);
            free_seen.add(map_free, !truth_occupied);
            if map_occupied && truth_occupied {
                errors.push(f64::from((map.height_m()[i] - truth.height_m()[i]).abs()));
            }
            if truth_occupied {
                labels_seen += 1;
                labels_right += usize::from(map.labels()[i] == truth.labels()[i]);
            }
            let p = f64::from(map.probability_at(i));
            let bin = ((p * CALIBRATION_BINS as f64) as usize).min(CALIBRATION_BINS - 1);
            bins[bin].0 += 1;
            bins[bin].1 += p;
            bins[bin].2 += usize::from(truth_occupied);
        }
    }
    let share = |a: usize, b: usize, empty: f64| if b == 0 { empty } else { a as f64 / b as f64 };
    let reliability: Vec<ReliabilityBin> = bins
        .iter()
        .map(|&(n, p_sum, occupied)| ReliabilityBin {
            cells: n,
            mean_probability: share_f(p_sum, n),
            occupied_share: share(occupied, n, 0.0),
        })
        .collect();
    let ece = reliability
        .iter()
        .map(|b| share(b.cells, observed, 0.0) * (b.mean_probability - b.occupied_share).abs())
        .sum();
    let accuracy = MapAccuracy {
        cells,
        observed_cells: observed,
        occupied_iou: occ.iou(),
        free_iou: free.iou(),
        miou: 0.5 * (occ.iou() + free.iou()),
        occupied_iou_observed: occ_seen.iou(),
        free_iou_observed: free_seen.iou(),
        miou_observed: 0.5 * (occ_seen.iou() + free_seen.iou()),
        height_mae_m: share_f(errors.iter().sum(), errors.len()),
        height_p95_m: percentile(&errors, 95.0),
        label_accuracy: share(labels_right, labels_seen, 1.0),
        ece,
        false_free_rate: share(called_free, truly_occupied, 0.0),
    };
    ScoredMap {
        accuracy,
        reliability,
    }
}

fn share_f(sum: f64, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vpush_map::MapConfig;
    use vpush_sim::{ObjectShape, Scene, SceneObject, ShelfGeometry};

    /// A 4 cm box standing at (0, 0.9): its truth, and an empty map of the same grid.
    fn one_box() -> (TrueMap, OccupancyHeightMap) {
        let config = MapConfig::default();
        let scene = Scene {
            seed: None,
            shelf: ShelfGeometry::default(),
            settled: true,
            objects: vec![SceneObject {
                name: "box".into(),
                shape: ObjectShape::Box {
                    size_m: [0.04, 0.04, 0.1],
                },
                mass_kg: 0.1,
                position_m: [0.0, 0.9, config.board_top_z_m + 0.05],
                orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            }],
        };
        let truth = TrueMap::of_scene(&scene, &config).expect("truth");
        let map = OccupancyHeightMap::new(config).expect("map");
        (truth, map)
    }

    fn region_cells(truth: &TrueMap) -> Vec<usize> {
        let r = truth.region();
        (r.row_begin..r.row_end)
            .flat_map(|row| (r.col_begin..r.col_end).map(move |col| truth.grid().index(row, col)))
            .collect()
    }

    #[test]
    fn an_unobserved_map_gets_nothing_right_and_a_perfect_one_everything() {
        let (truth, mut map) = one_box();
        let cells = region_cells(&truth);
        let occupied = truth.occupied_count();
        assert!(
            occupied > 300,
            "{occupied} cells under a 4 cm box of 2 mm cells"
        );
        let empty = map_accuracy(&map, &truth);
        assert_eq!((empty.cells, empty.observed_cells), (cells.len(), 0));
        assert_eq!(
            (empty.occupied_iou, empty.free_iou, empty.miou),
            (0.0, 0.0, 0.0)
        );
        assert_eq!(empty.false_free_rate, 0.0);
        // Observe every cell as the truth has it, many times (the log-odds saturate).
        for _ in 0..10 {
            for &i in &cells {
                map.observe_cell(i, truth.height_m()[i], truth.labels()[i]);
            }
        }
        let perfect = map_accuracy(&map, &truth);
        assert_eq!((perfect.miou, perfect.miou_observed), (1.0, 1.0));
        assert_eq!((perfect.height_mae_m, perfect.label_accuracy), (0.0, 1.0));
        assert_eq!(perfect.false_free_rate, 0.0);
        // Saturated probabilities: 1 / (1 + e^-3.5) = 0.9707 for the box, 1 / (1 + e^2) = 0.1192 for the board.
        let expected_ece = (occupied as f64 * (1.0 - 0.970_687_8)
            + (cells.len() - occupied) as f64 * 0.119_202_9)
            / cells.len() as f64;
        assert!(
            (perfect.ece - expected_ece).abs() < 1e-5,
            "{} against {expected_ece}",
            perfect.ece
        );
    }

    #[test]
    fn half_the_box_seen_as_board_is_half_the_occupied_iou_and_half_false_free() {
        let (truth, mut map) = one_box();
        let cells = region_cells(&truth);
        let box_cells: Vec<usize> = cells
            .iter()
            .copied()
            .filter(|&i| truth.is_occupied(i))
            .collect();
        let (seen_free, seen_right) = box_cells.split_at(box_cells.len() / 2);
        // Ten observations each, so that the log-odds are past the unknown band.
        for _ in 0..10 {
            for &i in seen_free {
                map.observe_cell(i, 0.0, 1);
            }
            for &i in seen_right {
                // Right cell, 2 cm too low.
                map.observe_cell(i, truth.height_m()[i] - 0.02, truth.labels()[i]);
            }
        }
        let scored = score_map(&map, &truth);
        let a = scored.accuracy;
        let n = box_cells.len() as f64;
        assert!((a.occupied_iou - seen_right.len() as f64 / n).abs() < 1e-12);
        assert!((a.false_free_rate - seen_free.len() as f64 / n).abs() < 1e-12);
        // No truly free cell is called free: the free IoU is 0 over the interior.
        assert_eq!(a.free_iou, 0.0);
        assert!((a.height_mae_m - 0.02).abs() < 1e-6 && (a.height_p95_m - 0.02).abs() < 1e-6);
        assert!((a.label_accuracy - seen_right.len() as f64 / n).abs() < 1e-12);
        assert_eq!(a.observed_cells, box_cells.len());
        // Over observed cells alone: every observed cell is truly occupied, half called so.
        assert!((a.occupied_iou_observed - seen_right.len() as f64 / n).abs() < 1e-12);
        assert_eq!(
            scored.reliability.iter().map(|b| b.cells).sum::<usize>(),
            box_cells.len()
        );
    }
}
