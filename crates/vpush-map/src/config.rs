//! Map configuration: grid extent, sensor model, thresholds. Where each default comes from: docs/reference.md.

use serde::{Deserialize, Serialize};

use vpush_core::setting::{check, check_interval, check_positive};

use crate::MapError;

/// How the height layer combines a new measurement with the stored one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeightUpdate {
    /// Keep the maximum measured height (the paper).
    Max,
    /// Overwrite with the latest measurement (what the reference code does).
    Latest,
}

/// Configuration of an [`crate::OccupancyHeightMap`].
///
/// Lengths are metres in the world frame (z up, +y into the shelf).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapConfig {
    /// Edge of a square cell. Square cells keep push angles undistorted (the reference's are not square).
    pub cell_size_m: f32,
    /// World x covered by the grid, `[min, max)`. Columns run along x.
    pub x_range_m: [f32; 2],
    /// World y covered by the grid, `[min, max)`. Rows run along y, row 0 at the front.
    pub y_range_m: [f32; 2],
    /// Points outside this world z band are ignored (they hit the floor or the board above).
    pub z_range_m: [f32; 2],
    /// World z of the top surface of the mapped board. Not a TOML key: a setup sets it from the shelf.
    #[serde(skip)]
    pub board_top_z_m: f32,
    /// A cell whose highest measurement is more than this above the board is a hit (occupied); lower is a miss.
    pub occupied_height_m: f32,
    /// World x of the evaluation region (the board interior), `[min, max)`. Not a TOML key: a setup sets it
    /// from the shelf's interior.
    #[serde(skip)]
    pub evaluation_x_m: [f32; 2],
    /// World y of the evaluation region (the board interior), `[min, max)`. Not a TOML key, as x.
    #[serde(skip)]
    pub evaluation_y_m: [f32; 2],
    /// Log-odds added on a hit.
    pub log_odds_hit: f32,
    /// Log-odds added on a miss (negative).
    pub log_odds_miss: f32,
    /// Lower clamp of the log-odds.
    pub log_odds_min: f32,
    /// Upper clamp of the log-odds.
    pub log_odds_max: f32,
    /// Half-width of the uncertain band around p = 0.5.
    pub tau_unknown: f32,
    /// Count uncertain cells as unknown in h(M) (the paper's literal definition). Off: only never-observed cells.
    pub unknown_counts_uncertain: bool,
    /// How the height layer is updated.
    pub height_update: HeightUpdate,
    /// Observe the cells under each pixel's footprint on the surface, not only those its point falls in.
    /// Without it, far and grazing surfaces leave holes whose size depends on the image resolution.
    pub surface_fill: bool,
    /// Two neighbouring pixels are on one surface unless the segment between them is within
    /// 90 deg - max_incidence_deg of the view ray (a depth jump at an occlusion edge).
    pub max_incidence_deg: f32,
    /// Neighbouring pixels farther apart than this are not on one surface.
    pub max_neighbour_gap_m: f32,
    /// Unknown regions smaller than this many cells are ignored when looking for the largest one.
    pub min_unknown_region_cells: usize,
}

impl Default for MapConfig {
    fn default() -> Self {
        Self {
            cell_size_m: 0.002,
            x_range_m: [-0.5, 0.5],
            y_range_m: [0.5, 1.1],
            z_range_m: [0.85, 1.2],
            board_top_z_m: 0.915,
            occupied_height_m: 0.01,
            evaluation_x_m: [-0.39, 0.39],
            evaluation_y_m: [0.70, 1.09],
            log_odds_hit: 0.85,
            log_odds_miss: -0.4,
            log_odds_min: -2.0,
            log_odds_max: 3.5,
            tau_unknown: 0.2,
            unknown_counts_uncertain: false,
            height_update: HeightUpdate::Max,
            surface_fill: true,
            max_incidence_deg: 85.0,
            max_neighbour_gap_m: 0.05,
            // The reference ignores unknown blobs under 160 of its 2.88 mm^2 pixels, i.e. about 460 mm^2.
            min_unknown_region_cells: 115,
        }
    }
}

/// Largest coordinate any map setting may have, metres: a shelf is metres across, not kilometres.
const MAX_COORDINATE_M: f32 = 10.0;

impl MapConfig {
    /// Checks every value; the map is only built from a configuration that passes.
    pub fn validate(&self) -> Result<(), MapError> {
        let c = self.cell_size_m;
        check_positive("map.cell_size_m", c, 0.1)?;
        let (lim, lim_neg) = (MAX_COORDINATE_M, -MAX_COORDINATE_M);
        for (name, range) in [
            ("map.x_range_m", self.x_range_m),
            ("map.y_range_m", self.y_range_m),
            ("map.z_range_m", self.z_range_m),
            ("map.evaluation_x_m", self.evaluation_x_m),
            ("map.evaluation_y_m", self.evaluation_y_m),
        ] {
            check_interval(name, range, lim_neg, lim, false)?;
        }
        let cells_x = f64::from(self.x_range_m[1] - self.x_range_m[0]) / f64::from(c);
        let cells_y = f64::from(self.y_range_m[1] - self.y_range_m[0]) / f64::from(c);
        if cells_x * cells_y > 2.0e7 {
            return Err(MapError::InvalidConfig(format!(
                "a {c} m cell over the map extent gives {:.0} cells; more than 2e7 (about 300 MB of layers) is surely a unit mistake",
                cells_x * cells_y
            )));
        }
        if cells_x < 1.0 || cells_y < 1.0 {
            return Err(MapError::InvalidConfig(format!(
                "cell_size_m = {c} is larger than the map extent"
            )));
        }
        let inside = |r: [f32; 2], outer: [f32; 2]| r[0] >= outer[0] && r[1] <= outer[1];
        if !inside(self.evaluation_x_m, self.x_range_m)
            || !inside(self.evaluation_y_m, self.y_range_m)
        {
            return Err(MapError::InvalidConfig(format!(
                "the evaluation region map.evaluation_x_m = {:?}, map.evaluation_y_m = {:?} must lie inside the map extent map.x_range_m = {:?}, map.y_range_m = {:?}",
                self.evaluation_x_m, self.evaluation_y_m, self.x_range_m, self.y_range_m
            )));
        }
        check("map.board_top_z_m", self.board_top_z_m, lim_neg, lim)?;
        check("map.occupied_height_m", self.occupied_height_m, 0.0, 1.0)?;
        check_positive("map.log_odds_hit", self.log_odds_hit, 20.0)?;
        check("map.log_odds_miss", self.log_odds_miss, -20.0, -1e-6)?;
        check("map.log_odds_min", self.log_odds_min, -50.0, -1e-6)?;
        check_positive("map.log_odds_max", self.log_odds_max, 50.0)?;
        check("map.tau_unknown", self.tau_unknown, 0.0, 0.4999)?;
        check_positive("map.max_incidence_deg", self.max_incidence_deg, 90.0)?;
        check_positive("map.max_neighbour_gap_m", self.max_neighbour_gap_m, 1.0)?;
        check(
            "map.min_unknown_region_cells",
            self.min_unknown_region_cells,
            0,
            20_000_000,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        assert!(MapConfig::default().validate().is_ok());
    }

    #[test]
    fn non_positive_cell_size_is_rejected_with_its_name() {
        for bad in [0.0, -0.002, f32::NAN, f32::INFINITY] {
            let config = MapConfig {
                cell_size_m: bad,
                ..MapConfig::default()
            };
            let message = config.validate().expect_err("must fail").to_string();
            assert!(message.contains("cell_size_m"), "{message}");
        }
    }

    #[test]
    fn evaluation_region_outside_the_grid_is_rejected() {
        let config = MapConfig {
            evaluation_x_m: [-0.6, 0.3],
            ..MapConfig::default()
        };
        assert!(config.validate().is_err());
    }

    #[test]
    fn unknown_toml_keys_are_rejected() {
        let parsed: Result<MapConfig, _> = serde_json::from_str(r#"{"cell_size": 0.002}"#);
        assert!(parsed.is_err());
    }
}
