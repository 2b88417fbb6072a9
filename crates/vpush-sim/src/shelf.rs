//! The shelf compartment: the board the objects stand on, the back wall, the side walls and the board above.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use vpush_core::setting::{check, check_interval, check_positive};

use crate::SimError;

/// Label of the board in label images and maps.
pub const LABEL_BOARD: u16 = 1;
/// Label of the back wall.
pub const LABEL_BACK_WALL: u16 = 2;
/// Label of the left side wall (at negative x).
pub const LABEL_LEFT_WALL: u16 = 3;
/// Label of the right side wall (at positive x).
pub const LABEL_RIGHT_WALL: u16 = 4;
/// Label of the board above the compartment.
pub const LABEL_UPPER_BOARD: u16 = 5;
/// Label of the robot itself (gripper and links) in label images; such pixels are masked (depth 0).
pub const LABEL_ROBOT: u16 = 6;
/// Label of object 0; object `i` has label `FIRST_OBJECT_LABEL + i`.
pub const FIRST_OBJECT_LABEL: u16 = 16;

/// The interior of the shelf compartment and the thickness of its parts, world frame, metres.
///
/// Defaults are the authors' shelf (docs/reference.md): interior x in [-0.39, 0.39],
/// y in [0.70, 1.09], board top at z = 0.915, 0.38 m clear height, 2 cm boards and walls.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShelfGeometry {
    /// Interior x extent, between the side walls' inner faces.
    pub interior_x_m: [f32; 2],
    /// Interior y extent, from the open front to the back wall's inner face.
    pub interior_y_m: [f32; 2],
    /// World z of the board's top surface.
    pub board_top_z_m: f32,
    /// Distance from the board's top to the underside of the board above.
    pub clear_height_m: f32,
    /// Thickness of the side and back walls.
    pub wall_thickness_m: f32,
    /// Thickness of the boards.
    pub board_thickness_m: f32,
}

impl Default for ShelfGeometry {
    fn default() -> Self {
        Self {
            interior_x_m: [-0.39, 0.39],
            interior_y_m: [0.70, 1.09],
            board_top_z_m: 0.915,
            clear_height_m: 0.38,
            wall_thickness_m: 0.02,
            board_thickness_m: 0.02,
        }
    }
}

/// One static box of the shelf.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticPart {
    /// Label written into label images.
    pub label: u16,
    /// Human-readable name.
    pub name: &'static str,
    /// World centre of the box.
    pub centre_m: Vec3,
    /// Half extents along world x, y, z.
    pub half_extents_m: Vec3,
}

impl ShelfGeometry {
    /// Checks that the numbers describe a compartment: a shelf of metres, not kilometres, whose geometry
    /// the collision library can handle.
    pub fn validate(&self) -> Result<(), SimError> {
        check_interval("shelf.interior_x_m", self.interior_x_m, -5.0, 5.0, false)?;
        check_interval("shelf.interior_y_m", self.interior_y_m, -5.0, 5.0, false)?;
        check("shelf.board_top_z_m", self.board_top_z_m, -5.0, 5.0)?;
        check_positive("shelf.clear_height_m", self.clear_height_m, 3.0)?;
        check_positive("shelf.wall_thickness_m", self.wall_thickness_m, 0.5)?;
        check_positive("shelf.board_thickness_m", self.board_thickness_m, 0.5)?;
        Ok(())
    }

    /// The same compartment within a micrometre (a scene file's shelf against the configured one).
    pub fn same_as(&self, other: &ShelfGeometry) -> bool {
        let a = [self.interior_x_m, self.interior_y_m].concat();
        let b = [other.interior_x_m, other.interior_y_m].concat();
        let rest = |g: &ShelfGeometry| {
            [
                g.board_top_z_m,
                g.clear_height_m,
                g.wall_thickness_m,
                g.board_thickness_m,
            ]
        };
        a.iter()
            .chain(&rest(self))
            .zip(b.iter().chain(&rest(other)))
            .all(|(x, y)| (x - y).abs() <= 1e-6)
    }

    /// World z of the underside of the board above.
    pub fn ceiling_z_m(&self) -> f32 {
        self.board_top_z_m + self.clear_height_m
    }

    /// The static boxes: board, back wall, two side walls, board above.
    pub fn static_parts(&self) -> [StaticPart; 5] {
        let [x0, x1] = self.interior_x_m;
        let [y0, y1] = self.interior_y_m;
        let (t, b) = (self.wall_thickness_m, self.board_thickness_m);
        let z_bottom = self.board_top_z_m - b;
        let z_top = self.ceiling_z_m() + b;
        let boxed = |label, name, min: Vec3, max: Vec3| StaticPart {
            label,
            name,
            centre_m: 0.5 * (min + max),
            half_extents_m: 0.5 * (max - min),
        };
        [
            boxed(
                LABEL_BOARD,
                "board",
                Vec3::new(x0 - t, y0, z_bottom),
                Vec3::new(x1 + t, y1 + t, self.board_top_z_m),
            ),
            boxed(
                LABEL_BACK_WALL,
                "back wall",
                Vec3::new(x0 - t, y1, z_bottom),
                Vec3::new(x1 + t, y1 + t, z_top),
            ),
            boxed(
                LABEL_LEFT_WALL,
                "left wall",
                Vec3::new(x0 - t, y0, z_bottom),
                Vec3::new(x0, y1 + t, z_top),
            ),
            boxed(
                LABEL_RIGHT_WALL,
                "right wall",
                Vec3::new(x1, y0, z_bottom),
                Vec3::new(x1 + t, y1 + t, z_top),
            ),
            boxed(
                LABEL_UPPER_BOARD,
                "upper board",
                Vec3::new(x0 - t, y0, self.ceiling_z_m()),
                Vec3::new(x1 + t, y1 + t, z_top),
            ),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_parts_match_the_reference_shelf() {
        let parts = ShelfGeometry::default().static_parts();
        let board = parts[0];
        assert!((board.centre_m.z + board.half_extents_m.z - 0.915).abs() < 1e-6);
        let right = parts[3];
        assert!((right.centre_m.x - right.half_extents_m.x - 0.39).abs() < 1e-6);
        let upper = parts[4];
        assert!((upper.centre_m.z - upper.half_extents_m.z - 1.295).abs() < 1e-5);
    }
}
