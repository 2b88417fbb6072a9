//! The 2.5D occupancy height map: a log-odds layer, an observed mask, a height layer and a label layer.

use serde::{Deserialize, Serialize};
use vpush_core::filled;

use crate::{CellRect, GridGeometry, HeightUpdate, MapConfig, MapError, LABEL_NONE};

/// What is known about a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellState {
    /// Never observed.
    Unknown,
    /// Observed, p < 0.5 - tau_unknown.
    Free,
    /// Observed, p > 0.5 + tau_unknown.
    Occupied,
    /// Observed, but p within tau_unknown of 0.5.
    Uncertain,
}

/// Cell counts by state over a region.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StateCounts {
    /// Never-observed cells.
    pub unknown: usize,
    /// Free cells.
    pub free: usize,
    /// Occupied cells.
    pub occupied: usize,
    /// Observed but uncertain cells.
    pub uncertain: usize,
}

impl StateCounts {
    /// All cells counted.
    pub fn total(&self) -> usize {
        self.unknown + self.free + self.occupied + self.uncertain
    }
}

/// One cell of the map, all layers: what [`OccupancyHeightMap::cell_record`] reads and
/// [`OccupancyHeightMap::set_cell_record`] writes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellRecord {
    /// Log-odds of occupancy (0 where never observed).
    pub log_odds: f32,
    /// Frames that observed the cell (0: unknown).
    pub observations: u16,
    /// Height above the board top, metres (NaN where never observed).
    pub height_m: f32,
    /// Label of the highest hit.
    pub label: u16,
}

/// The map: square cells, OctoMap log-odds, max height, label of the highest hit.
#[derive(Clone, Debug)]
pub struct OccupancyHeightMap {
    pub(crate) config: MapConfig,
    pub(crate) grid: GridGeometry,
    pub(crate) evaluation: CellRect,
    /// Log-odds of occupancy; 0 where never observed.
    pub(crate) log_odds: Vec<f32>,
    /// Frames that observed the cell (saturating). Zero means unknown; kept apart from the log-odds so that a
    /// cell that returns to p = 0.5 is not mistaken for an unobserved one (the reference's p == 0.5 test).
    pub(crate) observations: Vec<u16>,
    /// Height above the board top, metres; NaN where never observed.
    pub(crate) height_m: Vec<f32>,
    /// Label of the highest hit; [`LABEL_NONE`] where never observed.
    pub(crate) labels: Vec<u16>,
    /// Log-odds above which a cell is occupied.
    occupied_above: f32,
    /// Log-odds below which a cell is free.
    free_below: f32,
    pub(crate) scratch: crate::integrate::FrameScratch,
}

fn logit(p: f32) -> f32 {
    (p / (1.0 - p)).ln()
}

impl OccupancyHeightMap {
    /// An empty map (every cell unknown) for a configuration, which is validated first.
    pub fn new(config: MapConfig) -> Result<Self, MapError> {
        let grid = GridGeometry::from_config(&config)?;
        let evaluation = grid.cells_with_centres_in(config.evaluation_x_m, config.evaluation_y_m);
        if evaluation.cell_count() == 0 {
            return Err(MapError::InvalidConfig(
                "the evaluation region contains no cell centre".into(),
            ));
        }
        let n = grid.cell_count();
        Ok(Self {
            occupied_above: logit(0.5 + config.tau_unknown),
            free_below: logit(0.5 - config.tau_unknown),
            config,
            grid,
            evaluation,
            // Written here, not left to fault in page by page during the first views (`filled`).
            log_odds: filled(0.0, n),
            observations: filled(0, n),
            height_m: filled(f32::NAN, n),
            labels: filled(LABEL_NONE, n),
            // Made on the first frame.
            scratch: crate::integrate::FrameScratch::default(),
        })
    }

    /// Forgets everything (all cells unknown), keeping the allocation.
    pub fn clear(&mut self) {
        self.log_odds.fill(0.0);
        self.observations.fill(0);
        self.height_m.fill(f32::NAN);
        self.labels.fill(LABEL_NONE);
    }

    /// Forgets the cells whose highest hit was object `label` (they become unknown); returns how many. What
    /// a robot knows after pushing that object: where it stood is no longer known to be occupied, and later
    /// views see what is there now. `LABEL_NONE` forgets nothing.
    pub fn forget_label(&mut self, label: u16) -> usize {
        if label == LABEL_NONE {
            return 0;
        }
        let mut forgotten = 0;
        for i in 0..self.labels.len() {
            if self.labels[i] == label {
                self.log_odds[i] = 0.0;
                self.observations[i] = 0;
                self.height_m[i] = f32::NAN;
                self.labels[i] = LABEL_NONE;
                forgotten += 1;
            }
        }
        forgotten
    }

    /// The configuration the map was built with.
    pub fn config(&self) -> &MapConfig {
        &self.config
    }

    /// The grid geometry.
    pub fn grid(&self) -> &GridGeometry {
        &self.grid
    }

    /// The cells of the evaluation region (the board interior).
    pub fn evaluation_region(&self) -> CellRect {
        self.evaluation
    }

    /// Log-odds layer, row-major.
    pub fn log_odds(&self) -> &[f32] {
        &self.log_odds
    }

    /// Height above the board top in metres, row-major; NaN where never observed.
    pub fn height_m(&self) -> &[f32] {
        &self.height_m
    }

    /// Label layer, row-major.
    pub fn labels(&self) -> &[u16] {
        &self.labels
    }

    /// Number of frames that observed each cell, row-major.
    pub fn observation_counts(&self) -> &[u16] {
        &self.observations
    }

    /// Occupancy probability of a cell by index: 0.5 where unknown.
    #[inline]
    pub fn probability_at(&self, index: usize) -> f32 {
        probability_of_log_odds(self.log_odds[index])
    }

    /// The probability layer, row-major (what the VAE sees).
    pub fn probability_layer(&self) -> Vec<f32> {
        (0..self.log_odds.len())
            .map(|i| self.probability_at(i))
            .collect()
    }

    /// State of a cell by index.
    #[inline]
    pub fn state_at(&self, index: usize) -> CellState {
        self.state_of(self.observations[index], self.log_odds[index])
    }

    /// State of a cell observed `observations` times with log-odds `l` (one rule for every caller).
    #[inline]
    pub(crate) fn state_of(&self, observations: u16, l: f32) -> CellState {
        if observations == 0 {
            return CellState::Unknown;
        }
        if l > self.occupied_above {
            CellState::Occupied
        } else if l < self.free_below {
            CellState::Free
        } else {
            CellState::Uncertain
        }
    }

    /// State of a cell.
    pub fn state(&self, row: usize, col: usize) -> CellState {
        self.state_at(self.grid.index(row, col))
    }

    /// Whether a cell counts as unknown for h(M), by index (uncertain too when so configured).
    #[inline]
    pub fn counts_as_unknown(&self, index: usize) -> bool {
        self.counts_as_unknown_of(self.observations[index], self.log_odds[index])
    }

    /// Whether a cell observed `observations` times with log-odds `l` counts as unknown: [`Self::state_of`]'s
    /// rule without its branches (never observed, or uncertain when uncertain counts), for scans of the whole
    /// region where the states change too often to predict (the largest-region scan: 0.15 ms with the match on
    /// the state, 0.08 ms with this). A test holds the two rules together.
    #[inline]
    pub(crate) fn counts_as_unknown_of(&self, observations: u16, l: f32) -> bool {
        (observations == 0)
            | (self.config.unknown_counts_uncertain
                & (l >= self.free_below)
                & (l <= self.occupied_above))
    }

    /// Cell counts by state in a rectangle.
    pub fn state_counts_in(&self, rect: CellRect) -> StateCounts {
        let mut counts = StateCounts::default();
        for row in rect.row_begin..rect.row_end {
            for col in rect.col_begin..rect.col_end {
                match self.state_at(self.grid.index(row, col)) {
                    CellState::Unknown => counts.unknown += 1,
                    CellState::Free => counts.free += 1,
                    CellState::Occupied => counts.occupied += 1,
                    CellState::Uncertain => counts.uncertain += 1,
                }
            }
        }
        counts
    }

    /// Cell counts by state in the evaluation region.
    pub fn state_counts(&self) -> StateCounts {
        self.state_counts_in(self.evaluation)
    }

    /// Number of cells of the evaluation region that count as unknown: [`Self::state_counts`]' unknown cells,
    /// and its uncertain ones where they count, by the branch-free rule row by row (the environment counts
    /// twice a step: the match on each cell's state was 2 % of a training run).
    pub fn unknown_cell_count(&self) -> usize {
        let r = self.evaluation;
        (r.row_begin..r.row_end)
            .map(|row| {
                let cells = self.grid.index(row, r.col_begin)..self.grid.index(row, r.col_end);
                let observations = &self.observations[cells.clone()];
                (observations.iter().zip(&self.log_odds[cells]))
                    .filter(|&(&n, &l)| self.counts_as_unknown_of(n, l))
                    .count()
            })
            .sum()
    }

    /// h(M): the fraction of the evaluation region that is unknown (paper eq. 1; not Shannon entropy).
    pub fn entropy(&self) -> f32 {
        self.entropy_of(self.unknown_cell_count())
    }

    /// Coverage: the fraction of the evaluation region that is known, 1 - h(M).
    pub fn coverage(&self) -> f32 {
        self.coverage_of(self.unknown_cell_count())
    }

    /// h(M) of `unknown_cells` (what [`Self::unknown_cell_count`] returned), without counting them again: each
    /// count reads every cell of the region, and a step that needs h(M) and the coverage before and after a
    /// view would count them many times.
    pub fn entropy_of(&self, unknown_cells: usize) -> f32 {
        unknown_cells as f32 / self.evaluation.cell_count() as f32
    }

    /// The coverage of `unknown_cells`, 1 - h(M), as [`Self::entropy_of`].
    pub fn coverage_of(&self, unknown_cells: usize) -> f32 {
        1.0 - self.entropy_of(unknown_cells)
    }

    /// Everything the map holds about one cell, by index: to copy it, or to put it back after an edit.
    #[inline]
    pub fn cell_record(&self, index: usize) -> CellRecord {
        CellRecord {
            log_odds: self.log_odds[index],
            observations: self.observations[index],
            height_m: self.height_m[index],
            label: self.labels[index],
        }
    }

    /// Overwrites one cell by index with a record: how a prediction edits a copy of the map (an object moved
    /// by a push) and how it restores the cell afterwards. The record is taken as it is; a NaN height marks an
    /// unobserved cell only together with zero observations.
    #[inline]
    pub fn set_cell_record(&mut self, index: usize, record: CellRecord) {
        self.log_odds[index] = record.log_odds;
        self.observations[index] = record.observations;
        self.height_m[index] = record.height_m;
        self.labels[index] = record.label;
    }

    /// Applies one observation to one cell by index: a hit when `top_height_m` (above the board) exceeds
    /// `occupied_height_m`, else a miss; the height and label layers as configured. What integration does for
    /// every observed cell; public for sensors that measure heights directly and for synthetic maps.
    #[inline]
    pub fn observe_cell(&mut self, index: usize, top_height_m: f32, label: u16) {
        self.log_odds[index] = self.observed_log_odds(index, top_height_m);
        self.observations[index] = self.observations[index].saturating_add(1);
        let old = self.height_m[index];
        let replace = match self.config.height_update {
            HeightUpdate::Latest => true,
            HeightUpdate::Max => old.is_nan() || top_height_m > old,
        };
        if replace {
            self.height_m[index] = top_height_m;
            self.labels[index] = label;
        }
    }

    /// The log-odds of a cell after one more observation at `top_height_m` above the board: a hit above
    /// `occupied_height_m`, else a miss, clamped.
    #[inline]
    pub(crate) fn observed_log_odds(&self, index: usize, top_height_m: f32) -> f32 {
        let step = if top_height_m > self.config.occupied_height_m {
            self.config.log_odds_hit
        } else {
            self.config.log_odds_miss
        };
        (self.log_odds[index] + step).clamp(self.config.log_odds_min, self.config.log_odds_max)
    }
}

/// Information gain between two unknown-cell counts: the relative drop of unknown cells (paper eq. 2).
///
/// Zero when nothing was unknown before (the reference code divides by zero there).
pub fn information_gain(unknown_before: usize, unknown_after: usize) -> f32 {
    if unknown_before == 0 {
        return 0.0;
    }
    (unknown_before as f32 - unknown_after as f32) / unknown_before as f32
}

/// The occupancy probability of a log-odds value (one formula for every layer and snapshot).
#[inline]
pub fn probability_of_log_odds(log_odds: f32) -> f32 {
    1.0 - 1.0 / (1.0 + log_odds.exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_branch_free_unknown_rule_is_the_state_rule() {
        for uncertain_counts in [false, true] {
            let config = MapConfig {
                unknown_counts_uncertain: uncertain_counts,
                ..MapConfig::default()
            };
            let map = OccupancyHeightMap::new(config).expect("map");
            // Across the clamp range, through both thresholds and exactly on them.
            let mut values: Vec<f32> = (-220..=370).map(|k| k as f32 * 0.01).collect();
            values.extend([map.free_below, map.occupied_above]);
            for l in values {
                for observations in [0u16, 1, 7] {
                    let by_state = match map.state_of(observations, l) {
                        CellState::Unknown => true,
                        CellState::Uncertain => uncertain_counts,
                        CellState::Free | CellState::Occupied => false,
                    };
                    assert_eq!(
                        map.counts_as_unknown_of(observations, l),
                        by_state,
                        "l {l}, observed {observations} times, uncertain counts {uncertain_counts}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_new_map_is_all_unknown() {
        let map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        assert_eq!(map.entropy(), 1.0);
        assert_eq!(map.coverage(), 0.0);
        assert_eq!(
            map.state_counts().total(),
            map.evaluation_region().cell_count()
        );
    }

    #[test]
    fn one_hit_is_occupied_and_one_miss_is_uncertain() {
        // OctoMap's numbers: a hit gives p = 0.70056 > 0.7, a miss p = 0.401, inside the uncertain band.
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        map.observe_cell(0, 0.05, 3);
        map.observe_cell(1, 0.0, 1);
        assert_eq!(map.state_at(0), CellState::Occupied);
        assert_eq!(map.state_at(1), CellState::Uncertain);
        map.observe_cell(1, 0.0, 1);
        // Two misses give p = 0.31, still uncertain; the third gives 0.23.
        assert_eq!(map.state_at(1), CellState::Uncertain);
        map.observe_cell(1, 0.0, 1);
        assert_eq!(map.state_at(1), CellState::Free);
    }

    #[test]
    fn forgetting_an_object_makes_its_cells_unknown_and_leaves_the_rest() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        map.observe_cell(0, 0.05, 16);
        map.observe_cell(1, 0.07, 17);
        map.observe_cell(2, 0.0, 1);
        let before = map.entropy();
        assert_eq!(map.forget_label(16), 1);
        assert_eq!(map.state_at(0), CellState::Unknown);
        assert!(map.height_m()[0].is_nan() && map.labels()[0] == LABEL_NONE);
        assert_eq!(map.state_at(1), CellState::Occupied);
        assert_eq!(map.labels()[1], 17);
        assert_eq!(map.state_at(2), CellState::Uncertain);
        assert!(map.entropy() >= before);
        assert_eq!(
            map.forget_label(LABEL_NONE),
            0,
            "unlabelled cells are never forgotten"
        );
    }

    #[test]
    fn log_odds_are_clamped() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        for _ in 0..20 {
            map.observe_cell(0, 0.05, 3);
            map.observe_cell(1, 0.0, 1);
        }
        assert_eq!(map.log_odds()[0], 3.5);
        assert_eq!(map.log_odds()[1], -2.0);
    }

    #[test]
    fn height_keeps_the_maximum_and_its_label() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
        map.observe_cell(5, 0.10, 7);
        map.observe_cell(5, 0.04, 9);
        assert_eq!(map.height_m()[5], 0.10);
        assert_eq!(map.labels()[5], 7);
        let latest = MapConfig {
            height_update: HeightUpdate::Latest,
            ..MapConfig::default()
        };
        let mut map = OccupancyHeightMap::new(latest).expect("valid");
        map.observe_cell(5, 0.10, 7);
        map.observe_cell(5, 0.04, 9);
        assert_eq!(map.height_m()[5], 0.04);
    }

    #[test]
    fn the_unknown_count_is_the_state_counts_unknown_and_uncertain_where_they_count() {
        for uncertain_counts in [false, true] {
            let config = MapConfig {
                unknown_counts_uncertain: uncertain_counts,
                ..MapConfig::default()
            };
            let mut map = OccupancyHeightMap::new(config).expect("map");
            let r = map.evaluation_region();
            // Cells of every state, and cells outside the region, which never count.
            let (rows, cols) = (map.grid().rows, map.grid().cols);
            for row in r.row_begin.saturating_sub(3)..(r.row_end + 3).min(rows) {
                for col in (r.col_begin.saturating_sub(3)..(r.col_end + 3).min(cols)).step_by(3) {
                    let index = map.grid().index(row, col);
                    // Some columns all hits, the others all misses, from none to six observations.
                    let top_m = if (col / 3) % 3 == 0 { 0.1 } else { 0.0 };
                    for _ in 0..(row * 7 + col) % 7 {
                        map.observe_cell(index, top_m, 1);
                    }
                }
            }
            let counts = map.state_counts();
            assert!(
                counts.unknown > 0
                    && counts.uncertain > 0
                    && counts.free > 0
                    && counts.occupied > 0,
                "{counts:?}"
            );
            let uncertain = if uncertain_counts {
                counts.uncertain
            } else {
                0
            };
            assert_eq!(
                map.unknown_cell_count(),
                counts.unknown + uncertain,
                "uncertain counts {uncertain_counts}"
            );
        }
    }

    #[test]
    fn uncertain_cells_count_as_unknown_only_when_asked() {
        let config = MapConfig {
            unknown_counts_uncertain: true,
            ..MapConfig::default()
        };
        let mut map = OccupancyHeightMap::new(config).expect("valid");
        let r = map.evaluation_region();
        let index = map.grid().index(r.row_begin, r.col_begin);
        map.observe_cell(index, 0.0, 1);
        map.observe_cell(index, 0.0, 1);
        assert_eq!(map.unknown_cell_count(), r.cell_count());
        map.observe_cell(index, 0.0, 1);
        assert_eq!(map.unknown_cell_count(), r.cell_count() - 1);
    }

    #[test]
    fn information_gain_of_nothing_unknown_is_zero_not_nan() {
        assert_eq!(information_gain(0, 0), 0.0);
        assert_eq!(information_gain(100, 75), 0.25);
    }
}
