//! Ray marching through the map's 2.5D column model: the shared engine of predicted information gain.
//!
//! A known occupied cell is a solid column from the board up to its measured height; a free or uncertain cell
//! is empty above the board; an unknown cell is unknown space. A ray from a candidate camera pose walks the
//! cells under it in order (a 2D DDA in xy, with the ray's height at each cell) and ends where it reaches the
//! board or enters a known column, as a real depth ray would end on that surface.

use glam::Vec3;

use crate::{CellRect, CellState, OccupancyHeightMap};

/// What a ray meets in each cell of the evaluation region, for marching many rays through one map: a byte per
/// cell (known empty, unknown space, or a known column whose height the map holds). Planning walks six
/// million cells per step; the byte table of the region (76 kB) stays in the core's cache where the map's
/// state (its log-odds and observation counts, 900 kB) did not, and waiting for those loads was most of the
/// walk's time. The same ends as the map's own rule, bit for bit.
#[derive(Clone, Debug)]
pub struct ColumnTable {
    rect: CellRect,
    kinds: Vec<u8>,
}

const KNOWN_EMPTY: u8 = 0;
const UNKNOWN: u8 = 1;
const COLUMN: u8 = 2;

impl ColumnTable {
    /// The kind of a cell of unknown space.
    pub const UNKNOWN: u8 = UNKNOWN;
    /// The kind of a cell where a known column stands (its height is the map's).
    pub const COLUMN: u8 = COLUMN;

    /// The kind of every cell of the region, row by row ([`Self::UNKNOWN`], [`Self::COLUMN`] or known empty):
    /// what a walk of many rays at once reads.
    pub fn kinds(&self) -> &[u8] {
        &self.kinds
    }

    /// The region the table covers.
    pub fn region(&self) -> CellRect {
        self.rect
    }

    /// The table of a map's evaluation region (cells that count as unknown are unknown space).
    pub fn new(map: &OccupancyHeightMap) -> Self {
        let rect = map.evaluation_region();
        let mut kinds = Vec::with_capacity(rect.cell_count());
        for row in rect.row_begin..rect.row_end {
            kinds.extend(
                (rect.col_begin..rect.col_end).map(|col| kind_of(map, map.grid.index(row, col))),
            );
        }
        Self { rect, kinds }
    }

    /// Takes cell `index` (of the map's grid) again from `map`, after the cell was written: a table kept beside
    /// a map that is edited a few cells at a time (a forecast of a push) need not be built again. Cells outside
    /// the region are not in the table.
    pub fn refresh(&mut self, map: &OccupancyHeightMap, index: usize) {
        if let Some(local) = self.local_of(map, index) {
            self.kinds[local] = kind_of(map, index);
        }
    }

    /// Whether cell `index` (of the map's grid) is unknown space; cells outside the region are not.
    #[inline]
    pub fn is_unknown(&self, map: &OccupancyHeightMap, index: usize) -> bool {
        self.local_of(map, index)
            .is_some_and(|local| self.kinds[local] == UNKNOWN)
    }

    /// The table's cell of grid cell `index` of `map`, or None outside the region.
    #[inline]
    fn local_of(&self, map: &OccupancyHeightMap, index: usize) -> Option<usize> {
        let (row, col) = (index / map.grid.cols, index % map.grid.cols);
        let r = &self.rect;
        r.contains(row, col)
            .then(|| (row - r.row_begin) * (r.col_end - r.col_begin) + col - r.col_begin)
    }

    /// The grid index in `map` of the table's cell `local` (which must lie in the table): where a walk that
    /// keeps only the table's cell ends.
    #[inline]
    pub fn grid_index(&self, map: &OccupancyHeightMap, local: usize) -> usize {
        let r = &self.rect;
        let width = r.col_end - r.col_begin;
        map.grid
            .index(r.row_begin + local / width, r.col_begin + local % width)
    }
}

/// A cell's kind in the table: unknown space where the cell counts as unknown, else a column where it is
/// occupied, else known empty.
fn kind_of(map: &OccupancyHeightMap, index: usize) -> u8 {
    if map.counts_as_unknown(index) {
        UNKNOWN
    } else if map.state_at(index) == CellState::Occupied {
        COLUMN
    } else {
        KNOWN_EMPTY
    }
}

/// One cell a ray passes through.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellVisit {
    /// Row-major cell index.
    pub index: usize,
    /// Lowest height of the ray above the board inside the cell, metres.
    pub height_above_board_m: f32,
    /// Length of the ray inside the cell (up to where it ends), metres.
    pub length_m: f32,
    /// Distance from the ray's origin to where it leaves the cell (or ends), metres.
    pub distance_m: f32,
    /// The ray ends in this cell (on the board or against a column): it is the last visit.
    pub ends_here: bool,
}

/// What [`OccupancyHeightMap::march_ray_through`] tells of the unknown space a ray crosses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UnknownRun {
    /// The ray passed through unknown cell `index` for `length_m` metres.
    Cell {
        /// The cell (of the map's grid).
        index: usize,
        /// How far the ray runs inside it, metres.
        length_m: f32,
    },
    /// It entered a known cell after unknown ones.
    Left,
}

/// Where a ray ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RayEnd {
    /// On the board, in this cell.
    Board(usize),
    /// Against a known occupied column, in this cell.
    Column(usize),
    /// It left the map or its range without hitting anything.
    Open,
}

/// The part of a ray inside a rectangle of cells and a height band: metres along it, and the rectangle's rows
/// and columns as `[lo, hi)`.
struct ClippedRay {
    t0: f32,
    t1: f32,
    rows: (i64, i64),
    cols: (i64, i64),
}

/// The start of a ray's walk through a [`ColumnTable`], for walks of many rays at once that must take each
/// ray as [`OccupancyHeightMap::march_ray_through`] does; each step is that function's loop, which says what
/// it reads and in which order.
#[derive(Clone, Copy, Debug)]
pub struct TableWalk {
    /// Where the ray enters the region and the band, metres along it.
    pub t0: f32,
    /// Where it leaves them (or its range ends), metres along it.
    pub t1: f32,
    /// Its first cell in the map's grid.
    pub index: i64,
    /// Its first cell in the table.
    pub local: i64,
    /// The step to the next cell along a row (the same in the grid and the table): 1 or -1.
    pub step_col: i64,
    /// The step to the next cell along a column in the grid.
    pub index_row_step: i64,
    /// The step to the next cell along a column in the table.
    pub local_row_step: i64,
    /// Steps along a row left before the walk leaves the region.
    pub cols_left: i64,
    /// Steps along a column left before the walk leaves the region.
    pub rows_left: i64,
    /// Where the ray next crosses a column boundary, metres along it.
    pub t_next_col: f32,
    /// Where it next crosses a row boundary, metres along it.
    pub t_next_row: f32,
    /// Metres along the ray between two column boundaries.
    pub dt_col: f32,
    /// Metres along the ray between two row boundaries.
    pub dt_row: f32,
    /// The origin's height, metres.
    pub origin_z: f32,
    /// The unit direction's z.
    pub dz: f32,
    /// The ray's height where it starts, which stays its lowest where it does not descend, metres.
    pub z_level: f32,
}

impl OccupancyHeightMap {
    /// Marches a ray from `origin` along `direction` (need not be unit length) for at most `max_range_m`,
    /// calling `visit` for every cell it passes through, including the cell where it ends. `visit` returns
    /// `false` to stop early (the ray then counts as [`RayEnd::Open`]).
    pub fn march_ray(
        &self,
        origin: Vec3,
        direction: Vec3,
        max_range_m: f32,
        visit: impl FnMut(CellVisit) -> bool,
    ) -> RayEnd {
        let all = CellRect {
            row_begin: 0,
            row_end: self.grid.rows,
            col_begin: 0,
            col_end: self.grid.cols,
        };
        self.march_ray_within(all, f32::INFINITY, origin, direction, max_range_m, visit)
    }

    /// [`Self::march_ray`] restricted to a rectangle of cells and to the band up to `ceiling_m` above the board:
    /// the ray starts where it enters both and is open when it leaves the rectangle. Planners march through the
    /// evaluation region below the tallest clutter only, which skips the long stretch of unmapped floor between
    /// the camera and the shelf and the free air above the objects.
    pub fn march_ray_within(
        &self,
        rect: CellRect,
        ceiling_m: f32,
        origin: Vec3,
        direction: Vec3,
        max_range_m: f32,
        mut visit: impl FnMut(CellVisit) -> bool,
    ) -> RayEnd {
        let g = &self.grid;
        let board = self.config.board_top_z_m;
        let Some((d, clipped, mut walk)) =
            self.begin_walk(rect, ceiling_m, origin, direction, max_range_m)
        else {
            return RayEnd::Open;
        };
        let ClippedRay { t0, t1, rows, cols } = clipped;
        let (row_lo, row_hi, col_lo, col_hi) = (rows.0, rows.1, cols.0, cols.1);
        let mut t_enter = t0;
        loop {
            let t_exit = walk.t_exit(t1);
            // A descending ray is lowest where it leaves the cell.
            let z_low = if d.z < 0.0 {
                origin.z + d.z * t_exit
            } else {
                origin.z + d.z * t0.max(0.0)
            };
            let height = z_low - board;
            let index = g.index(walk.row as usize, walk.col as usize);
            // Where a descending ray meets the board inside this cell, it ends there.
            let t_end = if d.z < 0.0 && height <= 1e-4 {
                ((board - origin.z) / d.z).clamp(t_enter, t_exit)
            } else {
                t_exit
            };
            let end = if height <= 1e-4 {
                Some(RayEnd::Board(index))
            } else if self.state_at(index) == CellState::Occupied && height <= self.height_m[index]
            {
                Some(RayEnd::Column(index))
            } else {
                None
            };
            let visit_info = CellVisit {
                index,
                height_above_board_m: height.max(0.0),
                length_m: (t_end - t_enter).max(0.0),
                distance_m: t_end,
                ends_here: end.is_some(),
            };
            if !visit(visit_info) {
                return RayEnd::Open;
            }
            if let Some(end) = end {
                return end;
            }
            if t_exit >= t1 {
                return RayEnd::Open;
            }
            t_enter = t_exit;
            walk.step();
            if walk.col < col_lo || walk.row < row_lo || walk.col >= col_hi || walk.row >= row_hi {
                return RayEnd::Open;
            }
        }
    }

    /// [`Self::march_ray_within`] for many rays through one map, with the cells read from a [`ColumnTable`]: the
    /// same walk, bit for bit, reduced to what the planners' scores need: `run` hears of every unknown cell the
    /// ray passes through (not the one it ends in) and of the first known cell after unknown ones; the end is
    /// returned with its distance along the ray (where it meets the board or enters the column, as
    /// [`CellVisit::distance_m`]).
    ///
    /// Planning walks six million cells per step (GMC over 128 candidates after 3P); this walk took that step
    /// from 37 to 21 ms against [`Self::march_ray_within`] on the map's own state (docs/performance.md).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn march_ray_through(
        &self,
        table: &ColumnTable,
        ceiling_m: f32,
        origin: Vec3,
        direction: Vec3,
        max_range_m: f32,
        mut run: impl FnMut(UnknownRun),
    ) -> (RayEnd, f32) {
        let Some(walk) = self.table_walk(table, ceiling_m, origin, direction, max_range_m) else {
            return (RayEnd::Open, 0.0);
        };
        let TableWalk {
            t0,
            t1,
            mut index,
            mut local,
            step_col,
            index_row_step,
            local_row_step,
            mut cols_left,
            mut rows_left,
            mut t_next_col,
            mut t_next_row,
            dt_col,
            dt_row,
            origin_z,
            dz,
            z_level,
        } = walk;
        let board = self.config.board_top_z_m;
        let kinds = &table.kinds[..];
        let descending = dz < 0.0;
        let (mut t_enter, mut in_unknown) = (t0, false);
        // The same arithmetic as `march_ray_within`, with its per-step work pared down: the boundary chosen
        // once per step, the rectangle left when a per-axis count of steps runs out, no NaN rule in the
        // minimum (no boundary distance is NaN).
        loop {
            let along_col = t_next_col < t_next_row;
            let t = if along_col { t_next_col } else { t_next_row };
            let t_exit = if t < t1 { t } else { t1 };
            let z_low = if descending {
                origin_z + dz * t_exit
            } else {
                z_level
            };
            let height = z_low - board;
            let cell = index as usize;
            let kind = kinds[local as usize];
            if height <= 1e-4 {
                let t_end = if descending {
                    ((board - origin_z) / dz).clamp(t_enter, t_exit)
                } else {
                    t_exit
                };
                return (RayEnd::Board(cell), t_end);
            }
            if kind == COLUMN && height <= self.height_m[cell] {
                return (RayEnd::Column(cell), t_exit);
            }
            if kind == UNKNOWN {
                run(UnknownRun::Cell {
                    index: cell,
                    length_m: (t_exit - t_enter).max(0.0),
                });
                in_unknown = true;
            } else if in_unknown {
                run(UnknownRun::Left);
                in_unknown = false;
            }
            if t_exit >= t1 {
                return (RayEnd::Open, t_exit);
            }
            t_enter = t_exit;
            if along_col {
                t_next_col += dt_col;
                index += step_col;
                local += step_col;
                cols_left -= 1;
                if cols_left < 0 {
                    return (RayEnd::Open, t_exit);
                }
            } else {
                t_next_row += dt_row;
                index += index_row_step;
                local += local_row_step;
                rows_left -= 1;
                if rows_left < 0 {
                    return (RayEnd::Open, t_exit);
                }
            }
        }
    }

    /// Where the walk of a ray through `table` starts, as [`Self::march_ray_through`] takes it; None for a
    /// degenerate ray or one that misses the table's region and the band (which ends open at distance 0).
    #[inline]
    pub fn table_walk(
        &self,
        table: &ColumnTable,
        ceiling_m: f32,
        origin: Vec3,
        direction: Vec3,
        max_range_m: f32,
    ) -> Option<TableWalk> {
        let g = &self.grid;
        let (d, clipped, walk) =
            self.begin_walk(table.rect, ceiling_m, origin, direction, max_range_m)?;
        let ClippedRay { t0, t1, rows, cols } = clipped;
        let width = cols.1 - cols.0;
        // Steps left before the walk leaves the rectangle, along columns and along rows.
        let cols_left = if walk.step_col > 0 {
            cols.1 - 1 - walk.col
        } else {
            walk.col - cols.0
        };
        let rows_left = if walk.step_row > 0 {
            rows.1 - 1 - walk.row
        } else {
            walk.row - rows.0
        };
        Some(TableWalk {
            t0,
            t1,
            index: walk.row * g.cols as i64 + walk.col,
            local: (walk.row - rows.0) * width + walk.col - cols.0,
            step_col: walk.step_col,
            index_row_step: walk.step_row * g.cols as i64,
            local_row_step: walk.step_row * width,
            cols_left,
            rows_left,
            t_next_col: walk.t_next_col,
            t_next_row: walk.t_next_row,
            dt_col: walk.dt_col,
            dt_row: walk.dt_row,
            origin_z: origin.z,
            dz: d.z,
            z_level: origin.z + d.z * t0.max(0.0),
        })
    }

    /// The unit direction, the part of the ray to walk and the walk's start; None for a degenerate ray or one
    /// that misses `rect` and the band.
    #[inline(always)]
    fn begin_walk(
        &self,
        rect: CellRect,
        ceiling_m: f32,
        origin: Vec3,
        direction: Vec3,
        max_range_m: f32,
    ) -> Option<(Vec3, ClippedRay, Walk)> {
        let length = direction.length();
        if !(length > 0.0 && length.is_finite() && origin.is_finite() && max_range_m > 0.0) {
            return None;
        }
        let d = direction / length;
        let clipped = self.clip_ray(rect, ceiling_m, origin, d, max_range_m)?;
        let walk = Walk::start(
            &self.grid,
            origin,
            d,
            clipped.t0,
            clipped.rows,
            clipped.cols,
        );
        Some((d, clipped, walk))
    }

    /// The part of a ray (unit direction `d`) inside `rect` and the band from the board up to `ceiling_m`:
    /// None when it misses them.
    #[inline]
    fn clip_ray(
        &self,
        rect: CellRect,
        ceiling_m: f32,
        origin: Vec3,
        d: Vec3,
        max_range_m: f32,
    ) -> Option<ClippedRay> {
        let g = &self.grid;
        let board = self.config.board_top_z_m;
        if rect.row_begin >= rect.row_end.min(g.rows) || rect.col_begin >= rect.col_end.min(g.cols)
        {
            return None;
        }
        let (row_lo, row_hi) = (rect.row_begin as i64, rect.row_end.min(g.rows) as i64);
        let (col_lo, col_hi) = (rect.col_begin as i64, rect.col_end.min(g.cols) as i64);
        let (x_lo, x_hi) = (
            g.x_min_m + col_lo as f32 * g.cell_size_m,
            g.x_min_m + col_hi as f32 * g.cell_size_m,
        );
        let (y_lo, y_hi) = (
            g.y_min_m + row_lo as f32 * g.cell_size_m,
            g.y_min_m + row_hi as f32 * g.cell_size_m,
        );
        // Clip the ray to the rectangle's xy box (slab test), so that a camera outside it still marches it.
        let (mut t0, mut t1) = (0.0f32, max_range_m);
        for (o, dd, lo, hi) in [(origin.x, d.x, x_lo, x_hi), (origin.y, d.y, y_lo, y_hi)] {
            if dd.abs() < 1e-12 {
                if o < lo || o >= hi {
                    return None;
                }
            } else {
                let (a, b) = ((lo - o) / dd, (hi - o) / dd);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        // And to the band between the board plane (past it the ray is under the board) and the ceiling.
        if d.z < 0.0 {
            t1 = t1.min((board - origin.z) / d.z + 1e-6);
            if ceiling_m.is_finite() {
                t0 = t0.max((board + ceiling_m - origin.z) / d.z);
            }
        } else if origin.z > board + ceiling_m {
            return None;
        }
        (t0 < t1).then_some(ClippedRay {
            t0,
            t1,
            rows: (row_lo, row_hi),
            cols: (col_lo, col_hi),
        })
    }
}

/// The cell-by-cell walk of a ray through the grid (Amanatides and Woo): the current cell, the step direction
/// along columns and rows, where the ray next crosses a column or row boundary, and the distance between two
/// boundaries.
struct Walk {
    col: i64,
    row: i64,
    step_col: i64,
    step_row: i64,
    t_next_col: f32,
    t_next_row: f32,
    dt_col: f32,
    dt_row: f32,
}

impl Walk {
    /// Steps into the next cell, across whichever boundary comes first.
    #[inline(always)]
    fn step(&mut self) {
        if self.t_next_col < self.t_next_row {
            self.col += self.step_col;
            self.t_next_col += self.dt_col;
        } else {
            self.row += self.step_row;
            self.t_next_row += self.dt_row;
        }
    }

    /// Where the ray leaves the current cell, at most `t1`.
    #[inline(always)]
    fn t_exit(&self, t1: f32) -> f32 {
        self.t_next_col.min(self.t_next_row).min(t1)
    }

    /// The walk of the ray (unit direction `d`) from `t0` metres along it, inside `rows` x `cols`.
    #[inline]
    fn start(
        g: &crate::GridGeometry,
        origin: Vec3,
        d: Vec3,
        t0: f32,
        (row_lo, row_hi): (i64, i64),
        (col_lo, col_hi): (i64, i64),
    ) -> Self {
        let start = origin + d * (t0 + 1e-6);
        let inv = 1.0 / g.cell_size_m;
        let col = (((start.x - g.x_min_m) * inv) as i64).clamp(col_lo, col_hi - 1);
        let row = (((start.y - g.y_min_m) * inv) as i64).clamp(row_lo, row_hi - 1);
        let step_col: i64 = if d.x >= 0.0 { 1 } else { -1 };
        let step_row: i64 = if d.y >= 0.0 { 1 } else { -1 };
        let boundary = |cell: i64, step: i64, origin_m: f32| {
            origin_m + (cell + i64::from(step > 0)) as f32 * g.cell_size_m
        };
        let t_cross = |o: f32, dd: f32, edge: f32| {
            if dd.abs() < 1e-12 {
                f32::INFINITY
            } else {
                (edge - o) / dd
            }
        };
        let t_next_col = t_cross(origin.x, d.x, boundary(col, step_col, g.x_min_m));
        let t_next_row = t_cross(origin.y, d.y, boundary(row, step_row, g.y_min_m));
        let (dt_col, dt_row) = (
            if d.x.abs() < 1e-12 {
                f32::INFINITY
            } else {
                g.cell_size_m / d.x.abs()
            },
            if d.y.abs() < 1e-12 {
                f32::INFINITY
            } else {
                g.cell_size_m / d.y.abs()
            },
        );
        Self {
            col,
            row,
            step_col,
            step_row,
            t_next_col,
            t_next_row,
            dt_col,
            dt_row,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CellRecord, MapConfig};

    #[test]
    fn a_ray_down_onto_an_empty_map_ends_on_the_board_in_the_cell_below() {
        let map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let mut visited = Vec::new();
        let end = map.march_ray(
            Vec3::new(0.001, 0.901, 1.2),
            Vec3::new(0.0, 0.0, -1.0),
            2.0,
            |v| {
                visited.push(v.index);
                true
            },
        );
        let (row, col) = map.grid().cell_of(0.001, 0.901).expect("inside");
        assert_eq!(end, RayEnd::Board(map.grid().index(row, col)));
        assert_eq!(visited.len(), 1);
    }

    #[test]
    fn a_slanted_ray_stops_at_a_known_column_and_passes_over_lower_ones() {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let (r, c_low) = map.grid().cell_of(0.0, 0.9).expect("inside");
        let (_, c_high) = map.grid().cell_of(0.1, 0.9).expect("inside");
        let low = map.grid().index(r, c_low);
        let high = map.grid().index(r, c_high);
        map.observe_cell(low, 0.02, 20);
        map.observe_cell(high, 0.2, 21);
        // From x = -0.2 at 20 cm above the board, dropping 1 cm per 10 cm: over the 2 cm column at x = 0 (ray at
        // 18 cm) and into the 20 cm one at x = 0.1.
        let end = map.march_ray(
            Vec3::new(-0.2, 0.9, 0.915 + 0.2),
            Vec3::new(1.0, 0.0, -0.1),
            1.0,
            |_| true,
        );
        assert_eq!(end, RayEnd::Column(high));
    }

    #[test]
    fn rays_that_miss_the_map_or_are_degenerate_are_open() {
        let map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        assert_eq!(
            map.march_ray(Vec3::new(0.0, 0.9, 1.2), Vec3::Z, 1.0, |_| true),
            RayEnd::Open
        );
        assert_eq!(
            map.march_ray(Vec3::new(0.0, 0.9, 1.2), Vec3::ZERO, 1.0, |_| true),
            RayEnd::Open
        );
        assert_eq!(
            map.march_ray(Vec3::new(5.0, 0.9, 1.2), -Vec3::Y, 1.0, |_| true),
            RayEnd::Open
        );
        assert_eq!(
            map.march_ray(Vec3::NAN, -Vec3::Z, 1.0, |_| true),
            RayEnd::Open
        );
    }

    /// A map whose evaluation region is a patchwork: unknown cells, free board and columns 1 to 20 cm tall,
    /// chosen per 3 x 3 block by a hash, so that rays cross many runs and pass over low columns.
    fn patchwork_map() -> OccupancyHeightMap {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let r = map.evaluation_region();
        for row in r.row_begin..r.row_end {
            for col in r.col_begin..r.col_end {
                let h = ((row / 3) as u64 * 7919 + (col / 3) as u64 * 104_729)
                    .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    >> 58;
                let i = map.grid().index(row, col);
                match h {
                    0..=20 => {}
                    21..=50 => map.observe_cell(i, 0.0, 1),
                    _ => map.observe_cell(i, 0.01 * (h - 50) as f32, 2),
                }
            }
        }
        map
    }

    #[test]
    fn the_table_walk_visits_what_the_general_walk_visits_bit_for_bit() {
        let map = patchwork_map();
        let table = ColumnTable::new(&map);
        let region = map.evaluation_region();
        let mut rays = 0;
        for k in 0..4000u32 {
            // Cameras in front of and above the board, looking in every direction into it.
            let f = |m: u32| (k.wrapping_mul(m) % 1000) as f32 / 1000.0;
            let origin = Vec3::new(-0.3 + 0.6 * f(7), 0.55 + 0.3 * f(13), 0.95 + 0.4 * f(17));
            let direction = Vec3::new(-1.0 + 2.0 * f(31), 0.05 + f(37), -0.1 - f(41));
            let mut general = Vec::new();
            let mut end_distance = 0.0;
            let mut in_unknown = false;
            let end = map.march_ray_within(region, 0.25, origin, direction, 1.5, |visit| {
                if visit.ends_here {
                    end_distance = visit.distance_m;
                } else if map.counts_as_unknown(visit.index) {
                    general.push(UnknownRun::Cell {
                        index: visit.index,
                        length_m: visit.length_m,
                    });
                    in_unknown = true;
                } else if in_unknown {
                    general.push(UnknownRun::Left);
                    in_unknown = false;
                }
                true
            });
            let mut through = Vec::new();
            let (table_end, table_distance) =
                map.march_ray_through(&table, 0.25, origin, direction, 1.5, |run| {
                    through.push(run)
                });
            assert_eq!(table_end, end, "ray {k}");
            assert_eq!(through, general, "ray {k}");
            if end != RayEnd::Open {
                assert_eq!(table_distance.to_bits(), end_distance.to_bits(), "ray {k}");
                rays += 1;
            }
        }
        // The patchwork is crossed, not missed: most rays end on the board or a column.
        assert!(rays > 2000, "{rays} rays ended");
    }

    #[test]
    fn a_table_refreshed_at_the_cells_written_equals_a_table_built_anew() {
        let mut map = patchwork_map();
        let mut table = ColumnTable::new(&map);
        let r = map.evaluation_region();
        let records = [
            CellRecord {
                log_odds: 0.0,
                observations: 0,
                height_m: 0.0,
                label: 0,
            },
            CellRecord {
                log_odds: map.config().log_odds_max,
                observations: 1,
                height_m: 0.12,
                label: 5,
            },
            CellRecord {
                log_odds: map.config().log_odds_min,
                observations: 1,
                height_m: 0.0,
                label: 0,
            },
        ];
        // A block across the region's corner, so that some written cells lie outside the table.
        let mut written = Vec::new();
        for row in r.row_begin.saturating_sub(3)..r.row_begin + 40 {
            for col in r.col_begin.saturating_sub(3)..r.col_begin + 40 {
                let i = map.grid().index(row, col);
                map.set_cell_record(i, records[(row + 2 * col) % 3]);
                written.push(i);
            }
        }
        let anew = ColumnTable::new(&map);
        let changed = table
            .kinds
            .iter()
            .zip(&anew.kinds)
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            changed > 500,
            "the writes change the kinds of {changed} cells"
        );
        for &i in &written {
            table.refresh(&map, i);
        }
        assert_eq!(table.kinds, anew.kinds);
        assert_eq!(table.rect, anew.rect);
    }
}
