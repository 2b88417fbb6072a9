//! The true 2.5D map of a scene, on a map's own grid: what a perfect sensor would have mapped. Evaluations
//! score a map against it (`vpush-eval`), and a clairvoyant planner may plan with it.
//!
//! Each cell's truth is taken along the vertical line through its centre: the highest point of any object on
//! that line, intersected exactly with the object's box or cylinder at its pose (any yaw, and the small tilts
//! of settled scenes). A cell is occupied when that point is more than the map's `occupied_height_m` above the
//! board, as the map decides a hit; its label is that object's, and the board's where no object stands.

use glam::{Quat, Vec3};
use vpush_map::{CellRect, GridGeometry, MapConfig};
use vpush_sim::{ObjectShape, Scene, LABEL_BOARD};

use crate::EnvError;

/// The truth over a map's grid (every cell; [`TrueMap::region`] is the evaluation region).
#[derive(Clone, Debug, PartialEq)]
pub struct TrueMap {
    grid: GridGeometry,
    region: CellRect,
    /// Height above the board of the highest surface over each cell centre, metres (0 on the bare board).
    height_m: Vec<f32>,
    /// Label of that surface.
    labels: Vec<u16>,
    occupied_height_m: f32,
}

impl TrueMap {
    /// The truth of `scene` on the grid of `map` (its board height and evaluation region as a setup derives
    /// them).
    pub fn of_scene(scene: &Scene, map: &MapConfig) -> Result<Self, EnvError> {
        let grid = GridGeometry::from_config(map)?;
        let region = grid.cells_with_centres_in(map.evaluation_x_m, map.evaluation_y_m);
        let board = map.board_top_z_m;
        let mut height_m = vec![0.0f32; grid.cell_count()];
        let mut labels = vec![LABEL_BOARD; grid.cell_count()];
        for (k, object) in scene.objects.iter().enumerate() {
            let (position, orientation) = (object.position(), object.orientation());
            let (lo, hi) = object.shape.world_aabb(position, orientation);
            let cells = grid.cells_with_centres_in([lo.x, hi.x], [lo.y, hi.y]);
            let solid = Solid::new(&object.shape, position, orientation);
            for row in cells.row_begin..cells.row_end {
                for col in cells.col_begin..cells.col_end {
                    let [x, y] = grid.cell_centre(row, col);
                    let Some(top_z) = solid.top_at(x, y) else {
                        continue;
                    };
                    let i = grid.index(row, col);
                    let height = (top_z - board).max(0.0);
                    if labels[i] == LABEL_BOARD || height > height_m[i] {
                        height_m[i] = height;
                        labels[i] = Scene::object_label(k);
                    }
                }
            }
        }
        Ok(Self {
            grid,
            region,
            height_m,
            labels,
            occupied_height_m: map.occupied_height_m,
        })
    }

    /// The grid.
    pub fn grid(&self) -> &GridGeometry {
        &self.grid
    }

    /// The evaluation region (the board interior), where maps are scored.
    pub fn region(&self) -> CellRect {
        self.region
    }

    /// Height above the board of the highest surface over a cell's centre, metres, by grid index.
    pub fn height_m(&self) -> &[f32] {
        &self.height_m
    }

    /// The label of that surface, by grid index.
    pub fn labels(&self) -> &[u16] {
        &self.labels
    }

    /// Whether a cell (grid index) is truly occupied: its surface is above the map's hit threshold.
    pub fn is_occupied(&self, index: usize) -> bool {
        self.height_m
            .get(index)
            .is_some_and(|h| *h > self.occupied_height_m)
    }

    /// Truly occupied cells of the evaluation region.
    pub fn occupied_count(&self) -> usize {
        self.region_indices()
            .filter(|&i| self.is_occupied(i))
            .count()
    }

    /// Grid indices of the evaluation region, row by row.
    fn region_indices(&self) -> impl Iterator<Item = usize> + '_ {
        let r = self.region;
        (r.row_begin..r.row_end)
            .flat_map(move |row| (r.col_begin..r.col_end).map(move |col| self.grid.index(row, col)))
    }

    /// How much of the scene changed from `self` to `after` (the truth after pushes): the cells of the
    /// evaluation region whose occupancy differs, as a share of the cells occupied in either. 0 when nothing
    /// moved; 1 when no occupied cell stayed occupied.
    pub fn occupancy_change(&self, after: &TrueMap) -> f64 {
        let (mut changed, mut either) = (0usize, 0usize);
        for i in self.region_indices() {
            let (before, now) = (self.is_occupied(i), after.is_occupied(i));
            changed += usize::from(before != now);
            either += usize::from(before || now);
        }
        if either == 0 {
            0.0
        } else {
            changed as f64 / either as f64
        }
    }
}

/// An object's solid in its own frame, for vertical lines in the world.
struct Solid {
    kind: SolidKind,
    centre_m: Vec3,
    /// `object_from_world` rotation.
    object_from_world: Quat,
}

enum SolidKind {
    /// Half extents along the object's axes.
    Box(Vec3),
    /// Radius and half height along the object's z.
    Cylinder(f32, f32),
}

impl Solid {
    fn new(shape: &ObjectShape, centre_m: Vec3, world_from_object: Quat) -> Self {
        let kind = match *shape {
            ObjectShape::Box { size_m } => SolidKind::Box(0.5 * Vec3::from(size_m)),
            ObjectShape::Cylinder { radius_m, height_m } => {
                SolidKind::Cylinder(radius_m, 0.5 * height_m)
            }
        };
        Self {
            kind,
            centre_m,
            object_from_world: world_from_object.inverse(),
        }
    }

    /// The highest world z where the vertical line through `(x, y)` meets the solid, if it does.
    fn top_at(&self, x: f32, y: f32) -> Option<f32> {
        // The line is p(t) = (x, y, t); in the object frame a + t b.
        let a = self.object_from_world * (Vec3::new(x, y, 0.0) - self.centre_m);
        let b = self.object_from_world * Vec3::Z;
        let (mut t_lo, mut t_hi) = (f32::NEG_INFINITY, f32::INFINITY);
        let mut slab = |a: f32, b: f32, half: f32| {
            if b.abs() < 1e-9 {
                if a.abs() > half {
                    t_lo = f32::INFINITY;
                }
            } else {
                let (t0, t1) = ((-half - a) / b, (half - a) / b);
                t_lo = t_lo.max(t0.min(t1));
                t_hi = t_hi.min(t0.max(t1));
            }
        };
        match self.kind {
            SolidKind::Box(half) => {
                slab(a.x, b.x, half.x);
                slab(a.y, b.y, half.y);
                slab(a.z, b.z, half.z);
            }
            SolidKind::Cylinder(radius, half_height) => {
                slab(a.z, b.z, half_height);
                // (a_x + t b_x)^2 + (a_y + t b_y)^2 <= r^2.
                let qa = b.x * b.x + b.y * b.y;
                let qb = 2.0 * (a.x * b.x + a.y * b.y);
                let qc = a.x * a.x + a.y * a.y - radius * radius;
                if qa < 1e-9 {
                    if qc > 0.0 {
                        return None;
                    }
                } else {
                    let disc = qb * qb - 4.0 * qa * qc;
                    if disc < 0.0 {
                        return None;
                    }
                    let root = disc.sqrt();
                    t_lo = t_lo.max((-qb - root) / (2.0 * qa));
                    t_hi = t_hi.min((-qb + root) / (2.0 * qa));
                }
            }
        }
        (t_lo <= t_hi && t_hi.is_finite()).then_some(t_hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vpush_sim::{SceneObject, ShelfGeometry};

    fn scene(objects: Vec<SceneObject>) -> Scene {
        Scene {
            seed: None,
            shelf: ShelfGeometry::default(),
            objects,
            settled: true,
        }
    }

    fn object(shape: ObjectShape, position_m: [f32; 3], orientation: Quat) -> SceneObject {
        SceneObject {
            name: "test".into(),
            shape,
            mass_kg: 0.1,
            position_m,
            orientation_xyzw: orientation.to_array(),
        }
    }

    /// Cells whose centre lies in the footprint `inside(x, y)`, counted by hand over the grid.
    fn count_by_hand(grid: &GridGeometry, inside: impl Fn(f32, f32) -> bool) -> usize {
        let mut n = 0;
        for row in 0..grid.rows {
            for col in 0..grid.cols {
                let [x, y] = grid.cell_centre(row, col);
                n += usize::from(inside(x, y));
            }
        }
        n
    }

    fn occupied(truth: &TrueMap) -> usize {
        (0..truth.grid().cell_count())
            .filter(|&i| truth.is_occupied(i))
            .count()
    }

    #[test]
    fn a_box_at_thirty_degrees_covers_its_rotated_footprint_at_its_height() {
        let config = MapConfig::default();
        let board = config.board_top_z_m;
        let yaw = 30f32.to_radians();
        let (cx, cy) = (0.01, 0.9);
        let size = [0.1f32, 0.06, 0.2];
        let truth = TrueMap::of_scene(
            &scene(vec![object(
                ObjectShape::Box { size_m: size },
                [cx, cy, board + 0.1],
                Quat::from_rotation_z(yaw),
            )]),
            &config,
        )
        .expect("truth");
        let inside = |x: f32, y: f32| {
            let (dx, dy) = (x - cx, y - cy);
            let (u, v) = (
                dx * yaw.cos() + dy * yaw.sin(),
                -dx * yaw.sin() + dy * yaw.cos(),
            );
            u.abs() <= 0.05 && v.abs() <= 0.03
        };
        let by_hand = count_by_hand(truth.grid(), inside);
        let found = occupied(&truth);
        // Cells whose centre lies within rounding of the edge may go either way.
        assert!(
            (found as i64 - by_hand as i64).abs() <= 4,
            "{found} cells against {by_hand}"
        );
        let centre = truth.grid().cell_of(cx, cy).expect("inside");
        let i = truth.grid().index(centre.0, centre.1);
        assert!((truth.height_m()[i] - 0.2).abs() < 1e-5);
        assert_eq!(truth.labels()[i], Scene::object_label(0));
    }

    #[test]
    fn a_can_covers_its_disc_and_two_touching_objects_keep_the_taller_top() {
        let config = MapConfig::default();
        let board = config.board_top_z_m;
        let can = ObjectShape::Cylinder {
            radius_m: 0.033,
            height_m: 0.12,
        };
        let low = ObjectShape::Box {
            size_m: [0.06, 0.06, 0.05],
        };
        let truth = TrueMap::of_scene(
            &scene(vec![
                object(can, [-0.1, 0.9, board + 0.06], Quat::IDENTITY),
                // A low box touching the can's side at x = -0.067.
                object(low, [-0.037, 0.9, board + 0.025], Quat::IDENTITY),
            ]),
            &config,
        )
        .expect("truth");
        let disc = |x: f32, y: f32| (x + 0.1).powi(2) + (y - 0.9).powi(2) <= 0.033f32.powi(2);
        let square = |x: f32, y: f32| (x + 0.037).abs() <= 0.03 && (y - 0.9).abs() <= 0.03;
        let by_hand = count_by_hand(truth.grid(), |x, y| disc(x, y) || square(x, y));
        let found = occupied(&truth);
        assert!(
            (found as i64 - by_hand as i64).abs() <= 6,
            "{found} cells against {by_hand}"
        );
        let tall = truth.grid().cell_of(-0.1, 0.9).expect("cell");
        let i = truth.grid().index(tall.0, tall.1);
        assert!((truth.height_m()[i] - 0.12).abs() < 1e-5);
        let short = truth.grid().cell_of(-0.037, 0.9).expect("cell");
        let j = truth.grid().index(short.0, short.1);
        assert!((truth.height_m()[j] - 0.05).abs() < 1e-5);
        assert_eq!(truth.labels()[j], Scene::object_label(1));
    }

    #[test]
    fn a_tilted_box_is_highest_over_its_raised_corner() {
        let config = MapConfig::default();
        let board = config.board_top_z_m;
        // Turned by -5 degrees about y: the top face rises towards +x.
        let tilt = 5f32.to_radians();
        let half = Vec3::new(0.05, 0.04, 0.1);
        let centre = Vec3::new(0.2, 0.9, board + 0.1);
        let rotation = Quat::from_rotation_y(-tilt);
        let truth = TrueMap::of_scene(
            &scene(vec![object(
                ObjectShape::Box {
                    size_m: (2.0 * half).to_array(),
                },
                centre.to_array(),
                rotation,
            )]),
            &config,
        )
        .expect("truth");
        // Over x = centre - 0.03, the top face is at centre.z + half.z / cos(tilt) - 0.03 tan(tilt).
        let x = centre.x - 0.03;
        let cell = truth.grid().cell_of(x, centre.y).expect("cell");
        let [cx, _] = truth.grid().cell_centre(cell.0, cell.1);
        let expected = centre.z + half.z / tilt.cos() + (cx - centre.x) * tilt.tan() - board;
        let i = truth.grid().index(cell.0, cell.1);
        assert!(
            (truth.height_m()[i] - expected).abs() < 1e-4,
            "{} against {expected}",
            truth.height_m()[i]
        );
        // Its sides stay inside the tilted footprint, nothing beyond.
        let far = truth
            .grid()
            .cell_of(centre.x + 0.08, centre.y)
            .expect("cell");
        assert!(!truth.is_occupied(truth.grid().index(far.0, far.1)));
    }

    #[test]
    fn an_empty_board_is_free_everywhere() {
        let truth = TrueMap::of_scene(&scene(Vec::new()), &MapConfig::default()).expect("truth");
        assert_eq!(truth.occupied_count(), 0);
        assert!(truth.labels().iter().all(|l| *l == LABEL_BOARD));
    }
}
