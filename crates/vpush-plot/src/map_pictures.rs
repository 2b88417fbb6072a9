//! Pictures of a map and of depth images, for people: PNG with a legend or colour bar and a scale bar.
//!
//! Map pictures are top views: the back of the shelf at the top, world +x to the right, two pixels per cell.
//! Cells outside the evaluation region are drawn faded; the region is outlined.

use vpush_map::{CellState, DepthImage, OccupancyHeightMap, LABEL_NONE};

use crate::canvas::{ramp, Canvas, Colour, TURBO, VIRIDIS};

/// Colour of unknown cells in every map picture: mid grey, as in rviz (free light, occupied dark).
pub const UNKNOWN_COLOUR: Colour = [150, 150, 160];
const FREE_COLOUR: Colour = [242, 242, 242];
const UNCERTAIN_COLOUR: Colour = [246, 190, 80];
const OCCUPIED_COLOUR: Colour = [28, 28, 28];
const BACKGROUND: Colour = [255, 255, 255];
const PIXELS_PER_CELL: i64 = 2;
const MARGIN: i64 = 12;
const TITLE_H: i64 = 24;
const LEGEND_H: i64 = 64;

fn fade(c: Colour) -> Colour {
    c.map(|v| ((u16::from(v) + 2 * 190) / 3) as u8)
}

/// Draws the grid with a colour per cell, the title, the region outline and the scale bar; the caller adds the
/// legend in the band under the map, which starts at the returned y.
fn map_canvas(
    map: &OccupancyHeightMap,
    title: &str,
    colour_of: impl Fn(usize) -> Colour,
) -> (Canvas, i64) {
    let g = map.grid();
    let (w, h) = (
        g.cols as i64 * PIXELS_PER_CELL,
        g.rows as i64 * PIXELS_PER_CELL,
    );
    let mut canvas = Canvas::new(
        (w + 2 * MARGIN) as u32,
        (h + TITLE_H + LEGEND_H + 2 * MARGIN) as u32,
        BACKGROUND,
    );
    canvas.text(MARGIN, 8, title, 1, [0, 0, 0]);
    let region = map.evaluation_region();
    let top = MARGIN + TITLE_H;
    for row in 0..g.rows {
        for col in 0..g.cols {
            let c = colour_of(g.index(row, col));
            let c = if region.contains(row, col) {
                c
            } else {
                fade(c)
            };
            let y = top + (g.rows - 1 - row) as i64 * PIXELS_PER_CELL;
            canvas.fill_rect(
                MARGIN + col as i64 * PIXELS_PER_CELL,
                y,
                PIXELS_PER_CELL,
                PIXELS_PER_CELL,
                c,
            );
        }
    }
    let rx = MARGIN + region.col_begin as i64 * PIXELS_PER_CELL;
    let ry = top + (g.rows - region.row_end) as i64 * PIXELS_PER_CELL;
    let rw = (region.col_end - region.col_begin) as i64 * PIXELS_PER_CELL;
    let rh = (region.row_end - region.row_begin) as i64 * PIXELS_PER_CELL;
    canvas.outline_rect(rx - 1, ry - 1, rw + 2, rh + 2, [0, 0, 0]);
    // Scale bar: 10 cm, at the right of the legend band.
    let bar = (0.1 / g.cell_size_m * PIXELS_PER_CELL as f32).round() as i64;
    let legend_y = top + h + 10;
    let bx = MARGIN + w - bar;
    canvas.fill_rect(bx, legend_y + 30, bar, 4, [0, 0, 0]);
    canvas.text(bx + bar / 2 - 20, legend_y + 38, "10 cm", 1, [0, 0, 0]);
    canvas.text(bx - 24, legend_y + 4, "robot v", 1, [90, 90, 90]);
    (canvas, legend_y)
}

/// The occupancy states: unknown, free, uncertain, occupied.
pub fn occupancy_picture(map: &OccupancyHeightMap) -> Canvas {
    let colour = |i| match map.state_at(i) {
        CellState::Unknown => UNKNOWN_COLOUR,
        CellState::Free => FREE_COLOUR,
        CellState::Uncertain => UNCERTAIN_COLOUR,
        CellState::Occupied => OCCUPIED_COLOUR,
    };
    let title = format!(
        "occupancy   h(M) = {:.3}   coverage = {:.1} %",
        map.entropy(),
        100.0 * map.coverage()
    );
    let (mut canvas, y) = map_canvas(map, &title, colour);
    let mut x = MARGIN;
    for (c, name) in [
        (UNKNOWN_COLOUR, "unknown"),
        (FREE_COLOUR, "free"),
        (UNCERTAIN_COLOUR, "uncertain"),
        (OCCUPIED_COLOUR, "occupied"),
    ] {
        x = canvas.swatch(x, y, c, name);
    }
    canvas
}

/// The height layer, from the board (0) to `max_height_m`, unknown in its own colour.
pub fn height_picture(map: &OccupancyHeightMap, max_height_m: f32) -> Canvas {
    let max_height_m = if max_height_m.is_finite() && max_height_m > 0.0 {
        max_height_m
    } else {
        0.3
    };
    let heights = map.height_m();
    let colour = |i: usize| {
        let h = heights[i];
        if h.is_nan() {
            UNKNOWN_COLOUR
        } else {
            ramp(&VIRIDIS, h / max_height_m)
        }
    };
    let (mut canvas, y) = map_canvas(map, "height above the board", colour);
    let x = canvas.swatch(MARGIN, y, UNKNOWN_COLOUR, "unknown");
    let steps = 5;
    let ticks: Vec<(f32, String)> = (0..=steps)
        .map(|k| {
            let f = k as f32 / steps as f32;
            (f, format!("{:.0} cm", 100.0 * f * max_height_m))
        })
        .collect();
    canvas.colour_bar(x + 10, y, 360, |t| ramp(&VIRIDIS, t), &ticks);
    canvas
}

/// A distinct colour for a label: the board and the walls in greys, objects from a palette.
pub fn label_colour(label: u16) -> Colour {
    const PALETTE: [Colour; 12] = [
        [230, 25, 75],
        [60, 180, 75],
        [0, 130, 200],
        [245, 130, 48],
        [128, 128, 0],
        [70, 240, 240],
        [240, 50, 230],
        [210, 245, 60],
        [250, 190, 212],
        [0, 128, 128],
        [170, 110, 40],
        [128, 0, 0],
    ];
    match label {
        LABEL_NONE => FREE_COLOUR,
        1 => [215, 215, 215],
        2..=15 => [110, 80, 50],
        l => PALETTE[(l as usize - 16) % PALETTE.len()],
    }
}

/// The label layer: the id of the highest hit per cell, with a legend of the given names.
pub fn label_picture(map: &OccupancyHeightMap, names: &[(u16, String)]) -> Canvas {
    let labels = map.labels();
    let colour = |i: usize| {
        if map.state_at(i) == CellState::Unknown {
            UNKNOWN_COLOUR
        } else {
            label_colour(labels[i])
        }
    };
    let (mut canvas, y) = map_canvas(map, "label of the highest hit", colour);
    let mut x = canvas.swatch(MARGIN, y, UNKNOWN_COLOUR, "unknown");
    let mut line = 0;
    let limit = i64::from(canvas.width()) - 150;
    for (label, name) in names {
        let needed = 40 + 8 * name.len() as i64;
        if x + needed > limit {
            line += 1;
            x = MARGIN;
            if line > 1 {
                break;
            }
        }
        x = canvas.swatch(x, y + 22 * line, label_colour(*label), name);
    }
    canvas
}

/// A depth image coloured from `near_m` (blue) to `far_m` (red); invalid pixels black.
pub fn depth_picture(image: &DepthImage, near_m: f32, far_m: f32) -> Canvas {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let mut canvas = Canvas::new(
        (w + 2 * MARGIN) as u32,
        (h + TITLE_H + LEGEND_H + MARGIN) as u32,
        BACKGROUND,
    );
    canvas.text(MARGIN, 8, "depth along the optical axis", 1, [0, 0, 0]);
    let span = (far_m - near_m).max(1e-6);
    for (i, d) in image.depth_m().iter().enumerate() {
        let c = if DepthImage::is_valid_depth(*d) {
            ramp(&TURBO, (d - near_m) / span)
        } else {
            [0, 0, 0]
        };
        canvas.put(MARGIN + i as i64 % w, MARGIN + TITLE_H + i as i64 / w, c);
    }
    let y = MARGIN + TITLE_H + h + 10;
    let x = canvas.swatch(MARGIN, y, [0, 0, 0], "no hit");
    let ticks = [
        (0.0, format!("{near_m:.2} m")),
        (1.0, format!("{far_m:.2} m")),
    ];
    canvas.colour_bar(
        x + 30,
        y,
        (w - x - 60).clamp(60, 400),
        |t| ramp(&TURBO, t),
        &ticks,
    );
    canvas
}
