//! Pictures of a map and of depth images, for people: PNG with metric axes, a legend or colour bar and the
//! robot's side marked.
//!
//! Map pictures are top views of the board (the evaluation region and a 3 cm rim; the floor in front of the
//! shelf, which no camera maps, is left out): the back of the shelf at the top, world +x to the right, two
//! pixels per cell, axes in world metres. Cells outside the evaluation region are drawn faded; the region is
//! outlined.

use vpush_map::{CellRect, CellState, DepthImage, OccupancyHeightMap, LABEL_NONE};

use crate::canvas::{ramp, Canvas, Colour, TURBO, VIRIDIS};

/// Colour of unknown cells in every map picture: mid grey, as in rviz (free light, occupied dark).
pub const UNKNOWN_COLOUR: Colour = [150, 150, 160];
const FREE_COLOUR: Colour = [242, 242, 242];
const UNCERTAIN_COLOUR: Colour = [246, 190, 80];
const OCCUPIED_COLOUR: Colour = [28, 28, 28];
/// Depth pixels hidden by the robot's own gripper: masked, not "no hit".
const ROBOT_COLOUR: Colour = [255, 0, 255];
const BACKGROUND: Colour = [255, 255, 255];
const PIXELS_PER_CELL: i64 = 2;
const MARGIN: i64 = 12;
/// Room for the y axis's tick labels.
const AXIS_W: i64 = 52;
const TITLE_H: i64 = 24;
/// Room under the map for the x axis and the robot's side.
const AXIS_H: i64 = 40;
const LEGEND_H: i64 = 64;
/// Cells of rim drawn around the evaluation region.
const RIM_CELLS: usize = 15;

fn fade(c: Colour) -> Colour {
    c.map(|v| ((u16::from(v) + 2 * 190) / 3) as u8)
}

/// The cells drawn: the evaluation region and a rim, within the grid.
fn drawn_cells(map: &OccupancyHeightMap) -> CellRect {
    let (g, r) = (map.grid(), map.evaluation_region());
    CellRect {
        row_begin: r.row_begin.saturating_sub(RIM_CELLS),
        row_end: (r.row_end + RIM_CELLS).min(g.rows),
        col_begin: r.col_begin.saturating_sub(RIM_CELLS),
        col_end: (r.col_end + RIM_CELLS).min(g.cols),
    }
}

/// Ticks every 10 cm along both axes, labelled in world metres, and the robot's side under the map.
fn draw_axes(canvas: &mut Canvas, map: &OccupancyHeightMap, drawn: CellRect, origin: (i64, i64)) {
    let g = map.grid();
    let (left, top) = origin;
    let (w, h) = (
        (drawn.col_end - drawn.col_begin) as i64 * PIXELS_PER_CELL,
        (drawn.row_end - drawn.row_begin) as i64 * PIXELS_PER_CELL,
    );
    let [x0, y0] = g.cell_centre(drawn.row_begin, drawn.col_begin);
    let [x1, y1] = g.cell_centre(drawn.row_end - 1, drawn.col_end - 1);
    let px_per_m = PIXELS_PER_CELL as f32 / g.cell_size_m;
    let grey = [90, 90, 90];
    let mut tick = (x0 * 10.0).ceil() as i64;
    while tick as f32 / 10.0 <= x1 {
        let x = left + ((tick as f32 / 10.0 - x0) * px_per_m) as i64;
        canvas.fill_rect(x, top + h, 1, 5, [0, 0, 0]);
        let label = format!("{:.1}", tick as f32 / 10.0);
        canvas.text(x - 4 * label.len() as i64, top + h + 7, &label, 1, grey);
        tick += 1;
    }
    let mut tick = (y0 * 10.0).ceil() as i64;
    while tick as f32 / 10.0 <= y1 {
        let y = top + h - ((tick as f32 / 10.0 - y0) * px_per_m) as i64;
        canvas.fill_rect(left - 5, y, 5, 1, [0, 0, 0]);
        canvas.text(
            left - 44,
            y - 4,
            &format!("{:.1}", tick as f32 / 10.0),
            1,
            grey,
        );
        tick += 1;
    }
    canvas.text(left + w - 56, top + h + 7 + 12, "x [m]", 1, grey);
    canvas.text(left - 48, top - 12, "y [m]", 1, grey);
    // The robot stands in front of the shelf, below the picture.
    let mid = left + w / 2;
    let arrow_y = top + h + 22;
    canvas.fill_rect(mid, arrow_y, 2, 12, [0, 0, 0]);
    for k in 0..5 {
        canvas.fill_rect(mid - k, arrow_y + 12 - k, 2 * k + 2, 1, [0, 0, 0]);
    }
    canvas.text(
        mid + 10,
        arrow_y + 3,
        "robot side (shelf front)",
        1,
        [0, 0, 0],
    );
}

/// Draws the board's cells with a colour per cell, the title, the region outline, the axes and the scale bar;
/// the caller adds the legend in the band under the map, which starts at the returned y.
fn map_canvas(
    map: &OccupancyHeightMap,
    title: &str,
    colour_of: impl Fn(usize) -> Colour,
) -> (Canvas, i64) {
    let g = map.grid();
    let drawn = drawn_cells(map);
    let (w, h) = (
        (drawn.col_end - drawn.col_begin) as i64 * PIXELS_PER_CELL,
        (drawn.row_end - drawn.row_begin) as i64 * PIXELS_PER_CELL,
    );
    let mut canvas = Canvas::new(
        (w + AXIS_W + 2 * MARGIN) as u32,
        (h + TITLE_H + AXIS_H + LEGEND_H + 2 * MARGIN) as u32,
        BACKGROUND,
    );
    canvas.text(MARGIN, 8, title, 1, [0, 0, 0]);
    let region = map.evaluation_region();
    let (left, top) = (MARGIN + AXIS_W, MARGIN + TITLE_H);
    let px = |col: usize| left + (col - drawn.col_begin) as i64 * PIXELS_PER_CELL;
    let py = |row: usize| top + (drawn.row_end - 1 - row) as i64 * PIXELS_PER_CELL;
    for row in drawn.row_begin..drawn.row_end {
        for col in drawn.col_begin..drawn.col_end {
            let c = colour_of(g.index(row, col));
            let c = if region.contains(row, col) {
                c
            } else {
                fade(c)
            };
            canvas.fill_rect(px(col), py(row), PIXELS_PER_CELL, PIXELS_PER_CELL, c);
        }
    }
    let rw = (region.col_end - region.col_begin) as i64 * PIXELS_PER_CELL;
    let rh = (region.row_end - region.row_begin) as i64 * PIXELS_PER_CELL;
    canvas.outline_rect(
        px(region.col_begin) - 1,
        py(region.row_end - 1) - 1,
        rw + 2,
        rh + 2,
        [0, 0, 0],
    );
    draw_axes(&mut canvas, map, drawn, (left, top));
    // Scale bar: 10 cm, at the right of the legend band.
    let bar = (0.1 / g.cell_size_m * PIXELS_PER_CELL as f32).round() as i64;
    let legend_y = top + h + AXIS_H;
    let bx = left + w - bar;
    canvas.fill_rect(bx, legend_y + 30, bar, 4, [0, 0, 0]);
    canvas.text(bx + bar / 2 - 20, legend_y + 38, "10 cm", 1, [0, 0, 0]);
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
        "occupancy of the board   h(M) = {:.3}   coverage = {:.1} % of the outlined region",
        map.entropy(),
        100.0 * map.coverage()
    );
    let (mut canvas, y) = map_canvas(map, &title, colour);
    let mut x = MARGIN;
    for (c, name) in [
        (UNKNOWN_COLOUR, "unknown"),
        (FREE_COLOUR, "free"),
        (UNCERTAIN_COLOUR, "uncertain (0.3 < p < 0.7)"),
        (OCCUPIED_COLOUR, "occupied"),
    ] {
        x = canvas.swatch(x, y, c, name);
    }
    let observed = if map.config().unknown_counts_uncertain {
        "observed = free and occupied (uncertain counts as unknown)"
    } else {
        "observed = free, uncertain and occupied: coverage counts all three"
    };
    canvas.text(MARGIN, y + 24, observed, 1, [60, 60, 60]);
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
    let (mut canvas, y) = map_canvas(
        map,
        "label of the highest hit (legend: label id, object)",
        colour,
    );
    let mut x = canvas.swatch(MARGIN, y, UNKNOWN_COLOUR, "unknown");
    let mut line = 0;
    let limit = i64::from(canvas.width()) - 150;
    for (label, name) in names {
        let name = &format!("{label} {name}");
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

/// A depth image titled `title`, coloured from `near_m` (blue) to `far_m` (red); pixels with no measurement
/// black, and those the robot's own gripper hides (label `robot_label` in the image's labels) magenta.
pub fn depth_picture(
    image: &DepthImage,
    near_m: f32,
    far_m: f32,
    title: &str,
    robot_label: u16,
) -> Canvas {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let mut canvas = Canvas::new(
        (w + 2 * MARGIN) as u32,
        (h + TITLE_H + LEGEND_H + MARGIN) as u32,
        BACKGROUND,
    );
    canvas.text(MARGIN, 8, title, 1, [0, 0, 0]);
    let span = (far_m - near_m).max(1e-6);
    let labels = image.labels();
    for (i, d) in image.depth_m().iter().enumerate() {
        let c = if DepthImage::is_valid_depth(*d) {
            ramp(&TURBO, (d - near_m) / span)
        } else if labels.is_some_and(|l| l[i] == robot_label) {
            ROBOT_COLOUR
        } else {
            [0, 0, 0]
        };
        canvas.put(MARGIN + i as i64 % w, MARGIN + TITLE_H + i as i64 / w, c);
    }
    let y = MARGIN + TITLE_H + h + 10;
    let x = canvas.swatch(MARGIN, y, [0, 0, 0], "no hit");
    let x = canvas.swatch(x, y, ROBOT_COLOUR, "gripper (masked)");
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
    canvas.text(
        x + 30,
        y + 38,
        "depth along the optical axis",
        1,
        [60, 60, 60],
    );
    canvas
}

/// An oriented rectangle to outline on a map picture (an object's box), world metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxMark {
    /// Centre, world x and y.
    pub centre_m: [f32; 2],
    /// Direction of the first side from world +x, radians.
    pub major_axis_rad: f32,
    /// Half the sides.
    pub half_extents_m: [f32; 2],
}

/// The pixel of a world point on a picture drawn by `map_canvas`.
fn pixel_of(map: &OccupancyHeightMap, p: [f32; 2]) -> (i64, i64) {
    let g = map.grid();
    let drawn = drawn_cells(map);
    let (left, top) = (MARGIN + AXIS_W, MARGIN + TITLE_H);
    let col = (p[0] - g.x_min_m) / g.cell_size_m - drawn.col_begin as f32;
    let row = (p[1] - g.y_min_m) / g.cell_size_m;
    let ppc = PIXELS_PER_CELL as f32;
    (
        left + (col * ppc).round() as i64,
        top + ((drawn.row_end as f32 - row) * ppc).round() as i64,
    )
}

/// The label picture with objects' boxes outlined in black and points (grasps) marked with a red cross.
pub fn label_picture_with_marks(
    map: &OccupancyHeightMap,
    names: &[(u16, String)],
    boxes: &[BoxMark],
    points_m: &[[f32; 2]],
) -> Canvas {
    let mut canvas = label_picture(map, names);
    for b in boxes {
        let (c, s) = (b.major_axis_rad.cos(), b.major_axis_rad.sin());
        let [hl, hs] = b.half_extents_m;
        let corner =
            |u: f32, v: f32| [b.centre_m[0] + u * c - v * s, b.centre_m[1] + u * s + v * c];
        let corners = [
            corner(hl, hs),
            corner(-hl, hs),
            corner(-hl, -hs),
            corner(hl, -hs),
        ];
        for k in 0..4 {
            let (a, e) = (corners[k], corners[(k + 1) % 4]);
            let steps = 200;
            for i in 0..=steps {
                let t = i as f32 / steps as f32;
                let (x, y) = pixel_of(map, [a[0] + t * (e[0] - a[0]), a[1] + t * (e[1] - a[1])]);
                canvas.put(x, y, [0, 0, 0]);
            }
        }
    }
    for p in points_m {
        let (x, y) = pixel_of(map, *p);
        for d in -4..=4 {
            canvas.put(x + d, y + d, [220, 0, 0]);
            canvas.put(x + d, y - d, [220, 0, 0]);
        }
    }
    canvas
}
