//! Grid geometry: which world rectangle a cell covers, and back.
//!
//! Rows run along world y (row 0 at the front, `y_range_m[0]`), columns along world x (column 0 at
//! `x_range_m[0]`), as in the reference code, so its numbers carry over. Cell `(row, col)` covers
//! `[x0 + col c, x0 + (col + 1) c) x [y0 + row c, y0 + (row + 1) c)`; its centre is half a cell in.

use serde::{Deserialize, Serialize};

use crate::{MapConfig, MapError};

/// The placement and size of a square-celled grid in the world xy plane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridGeometry {
    /// World x of the left edge of column 0, metres.
    pub x_min_m: f32,
    /// World y of the front edge of row 0, metres.
    pub y_min_m: f32,
    /// Edge length of a cell, metres.
    pub cell_size_m: f32,
    /// Number of rows (along y).
    pub rows: usize,
    /// Number of columns (along x).
    pub cols: usize,
}

/// A half-open rectangle of cells, `rows.0..rows.1` by `cols.0..cols.1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellRect {
    /// First row.
    pub row_begin: usize,
    /// One past the last row.
    pub row_end: usize,
    /// First column.
    pub col_begin: usize,
    /// One past the last column.
    pub col_end: usize,
}

impl CellRect {
    /// Number of cells in the rectangle.
    pub fn cell_count(&self) -> usize {
        (self.row_end - self.row_begin) * (self.col_end - self.col_begin)
    }

    /// Whether the cell lies in the rectangle.
    pub fn contains(&self, row: usize, col: usize) -> bool {
        (self.row_begin..self.row_end).contains(&row)
            && (self.col_begin..self.col_end).contains(&col)
    }
}

impl GridGeometry {
    /// The grid of a validated configuration.
    pub fn from_config(config: &MapConfig) -> Result<Self, MapError> {
        config.validate()?;
        let c = f64::from(config.cell_size_m);
        let cols = (f64::from(config.x_range_m[1] - config.x_range_m[0]) / c).round() as usize;
        let rows = (f64::from(config.y_range_m[1] - config.y_range_m[0]) / c).round() as usize;
        Ok(Self {
            x_min_m: config.x_range_m[0],
            y_min_m: config.y_range_m[0],
            cell_size_m: config.cell_size_m,
            rows: rows.max(1),
            cols: cols.max(1),
        })
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.rows * self.cols
    }

    /// Row-major index of a cell.
    #[inline]
    pub fn index(&self, row: usize, col: usize) -> usize {
        row * self.cols + col
    }

    /// The cell containing a world point, or `None` outside the grid (NaN included).
    #[inline]
    pub fn cell_of(&self, x_m: f32, y_m: f32) -> Option<(usize, usize)> {
        let col = (x_m - self.x_min_m) / self.cell_size_m;
        let row = (y_m - self.y_min_m) / self.cell_size_m;
        // The comparisons are false for NaN, so NaN points fall out here; truncation is floor for these
        // non-negative values (and avoids a libm call).
        if col >= 0.0 && row >= 0.0 && (col as usize) < self.cols && (row as usize) < self.rows {
            Some((row as usize, col as usize))
        } else {
            None
        }
    }

    /// World xy of a cell's centre.
    #[inline]
    pub fn cell_centre(&self, row: usize, col: usize) -> [f32; 2] {
        [
            self.x_min_m + (col as f32 + 0.5) * self.cell_size_m,
            self.y_min_m + (row as f32 + 0.5) * self.cell_size_m,
        ]
    }

    /// The cells whose centres lie in the world rectangle `x [x0, x1) x y [y0, y1)`, clipped to the grid.
    pub fn cells_with_centres_in(&self, x_m: [f32; 2], y_m: [f32; 2]) -> CellRect {
        // Computed in f64 so that a boundary that falls on a cell edge is not moved by f32 rounding.
        let c = f64::from(self.cell_size_m);
        let first = |v: f32, origin: f32, n: usize| {
            let k = (f64::from(v - origin) / c - 0.5).ceil();
            k.clamp(0.0, n as f64) as usize
        };
        CellRect {
            row_begin: first(y_m[0], self.y_min_m, self.rows),
            row_end: first(y_m[1], self.y_min_m, self.rows),
            col_begin: first(x_m[0], self.x_min_m, self.cols),
            col_end: first(x_m[1], self.x_min_m, self.cols),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_grid_is_500_by_300_square_cells() {
        let grid = GridGeometry::from_config(&MapConfig::default()).expect("valid");
        assert_eq!((grid.rows, grid.cols), (300, 500));
    }

    #[test]
    fn cell_of_and_cell_centre_round_trip() {
        let grid = GridGeometry::from_config(&MapConfig::default()).expect("valid");
        for (row, col) in [(0, 0), (17, 400), (299, 499)] {
            let [x, y] = grid.cell_centre(row, col);
            assert_eq!(grid.cell_of(x, y), Some((row, col)));
        }
        assert_eq!(grid.cell_of(f32::NAN, 0.7), None);
        assert_eq!(grid.cell_of(-0.51, 0.7), None);
        assert_eq!(grid.cell_of(0.0, 1.1), None);
    }

    #[test]
    fn evaluation_region_is_the_board_interior() {
        let config = MapConfig::default();
        let grid = GridGeometry::from_config(&config).expect("valid");
        let region = grid.cells_with_centres_in(config.evaluation_x_m, config.evaluation_y_m);
        // 0.78 m x 0.39 m at 2 mm.
        assert_eq!(region.col_end - region.col_begin, 390);
        assert_eq!(region.row_end - region.row_begin, 195);
        let [x, y] = grid.cell_centre(region.row_begin, region.col_begin);
        assert!(x > -0.39 && x < -0.388 && y > 0.70 && y < 0.702, "{x} {y}");
    }
}
