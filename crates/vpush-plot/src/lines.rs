//! Lines with standard-error bands (a metric against the view number, one line per method), the figure of a
//! viewpoint evaluation (bars of the final result beside the per-view curves), and the reliability diagram of
//! a map's occupancy probabilities.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::charts::{draw_bars, draw_error, method_colour, render, Bar, FONT, PALETTE};
use crate::PlotError;

/// One method's line: `(x, mean, standard error)` in x order.
pub struct Series<'a> {
    /// The method (its name sets the colour, [`method_colour`]).
    pub label: &'a str,
    /// The points.
    pub points: Vec<(f64, f64, f64)>,
}

/// One panel of lines sharing axes.
pub struct LinePanel<'a> {
    /// The panel's title.
    pub title: &'a str,
    /// What x is, with its unit.
    pub x_label: &'a str,
    /// What y is, with its unit.
    pub y_label: &'a str,
    /// One line per method.
    pub series: Vec<Series<'a>>,
}

/// The y range of a panel's bands, padded by 5 %.
fn y_range(series: &[Series<'_>]) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .flat_map(|s| &s.points)
        .filter(|p| p.1.is_finite() && p.2.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1 - p.2), hi.max(p.1 + p.2))
        });
    if !lo.is_finite() || hi - lo < 1e-9 {
        let centre = if lo.is_finite() { lo } else { 0.0 };
        return (centre - 1.0, centre + 1.0);
    }
    (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
}

/// Draws one panel: a shaded band of ± one standard error around each method's mean line, a legend.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &LinePanel<'_>,
) -> Result<(), PlotError> {
    let x_max = panel
        .series
        .iter()
        .flat_map(|s| &s.points)
        .map(|p| p.0)
        .filter(|x| x.is_finite())
        .fold(1.0, f64::max);
    let (lo, hi) = y_range(&panel.series);
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title, (FONT, 16))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(-0.1f64..x_max + 0.1, lo..hi)
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label)
        .y_desc(panel.y_label)
        .x_labels(x_max as usize + 2)
        .label_style((FONT, 13))
        .draw()
        .map_err(draw_error)?;
    for series in &panel.series {
        let colour = PALETTE[method_colour(series.label)];
        let finite: Vec<(f64, f64, f64)> = series
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite())
            .collect();
        let band: Vec<(f64, f64)> = finite
            .iter()
            .map(|p| (p.0, p.1 + p.2))
            .chain(finite.iter().rev().map(|p| (p.0, p.1 - p.2)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.2).filled(),
            )))
            .map_err(draw_error)?;
        chart
            .draw_series(LineSeries::new(
                finite.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))
            .map_err(draw_error)?
            .label(series.label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2)));
        chart
            .draw_series(
                finite
                    .iter()
                    .map(|p| Circle::new((p.0, p.1), 3, colour.filled())),
            )
            .map_err(draw_error)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 13))
        .draw()
        .map_err(draw_error)?;
    Ok(())
}

/// Panels of lines stacked vertically.
pub fn line_chart(path: &Path, panels: &[LinePanel<'_>]) -> Result<(), PlotError> {
    let rows = panels.len().max(1);
    render(path, (760, 320 * rows as u32), |root| {
        for (area, panel) in root.split_evenly((rows, 1)).iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        Ok(())
    })
}

/// The figure of a viewpoint evaluation: the bars of the final result on the left, the line panels stacked on
/// the right.
pub fn bars_and_lines_chart(
    path: &Path,
    (title, y_label): (&str, &str),
    bars: &[Bar<'_>],
    panels: &[LinePanel<'_>],
) -> Result<(), PlotError> {
    let rows = panels.len().max(1) as u32;
    let bars_width = (160 + 130 * bars.len().max(1) as u32).max(480);
    render(path, (bars_width + 760, 320 * rows.max(2)), |root| {
        let (left, right) = root.split_horizontally(bars_width);
        draw_bars(&left, title, y_label, bars)?;
        for (area, panel) in right.split_evenly((rows as usize, 1)).iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        Ok(())
    })
}

/// One bin of a reliability diagram.
pub struct ReliabilityPoint {
    /// Lower and upper edge of the bin's probability.
    pub bin: (f64, f64),
    /// Cells in it.
    pub cells: usize,
    /// Their mean predicted probability.
    pub mean_probability: f64,
    /// The share of them truly occupied.
    pub occupied_share: f64,
}

/// The reliability diagram of occupancy probabilities: per bin, the share truly occupied against the mean
/// predicted probability (the diagonal is perfect calibration), each point labelled with its cell count.
pub fn reliability_chart(
    path: &Path,
    title: &str,
    points: &[ReliabilityPoint],
) -> Result<(), PlotError> {
    render(path, (620, 600), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 17))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..1f64, 0f64..1.05f64)
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .x_desc("predicted occupancy probability (bin mean)")
            .y_desc("share of cells truly occupied")
            .label_style((FONT, 13))
            .draw()
            .map_err(draw_error)?;
        chart
            .draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], BLACK.mix(0.4)))
            .map_err(draw_error)?
            .label("perfect calibration")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLACK.mix(0.4)));
        let colour = PALETTE[0];
        for p in points.iter().filter(|p| p.cells > 0) {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(p.bin.0, 0.0), (p.bin.1, p.occupied_share)],
                    colour.mix(0.25).filled(),
                )))
                .map_err(draw_error)?;
            chart
                .draw_series(std::iter::once(Circle::new(
                    (p.mean_probability, p.occupied_share),
                    5,
                    colour.filled(),
                )))
                .map_err(draw_error)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{}", p.cells),
                    (p.bin.0 + 0.005, (p.occupied_share + 0.03).min(1.02)),
                    (FONT, 11).into_font(),
                )))
                .map_err(draw_error)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()
            .map_err(draw_error)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coloured_pixels(path: &Path, colour: [u8; 3]) -> usize {
        let image = image::open(path).expect("png").to_rgb8();
        image.pixels().filter(|p| p.0 == colour).count()
    }

    #[test]
    fn a_method_keeps_its_colour_whatever_its_position() {
        let dir = std::env::temp_dir().join(format!("vpush-lines-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let line = |label| Series {
            label,
            points: vec![(0.0, 1.0, 0.1), (1.0, 0.8, 0.1), (2.0, 0.7, 0.05)],
        };
        let panel = |series| LinePanel {
            title: "h(M)",
            x_label: "views after 3P",
            y_label: "h(M)",
            series,
        };
        let gmc = PALETTE[method_colour("gmc")].rgb();
        let gmc = [gmc.0, gmc.1, gmc.2];
        line_chart(&dir.join("a.png"), &[panel(vec![line("gmc")])]).expect("a");
        line_chart(
            &dir.join("b.png"),
            &[panel(vec![line("random"), line("gmc")])],
        )
        .expect("b");
        assert!(coloured_pixels(&dir.join("a.png"), gmc) > 100);
        assert!(coloured_pixels(&dir.join("b.png"), gmc) > 100);
        assert_ne!(method_colour("gmc"), method_colour("random"));
        let points: Vec<ReliabilityPoint> = (0..10)
            .map(|k| ReliabilityPoint {
                bin: (0.1 * k as f64, 0.1 * (k + 1) as f64),
                cells: 100 * k,
                mean_probability: 0.1 * k as f64 + 0.05,
                occupied_share: 0.1 * k as f64,
            })
            .collect();
        reliability_chart(&dir.join("r.png"), "calibration", &points).expect("reliability");
        let blue = PALETTE[0].rgb();
        assert!(coloured_pixels(&dir.join("r.png"), [blue.0, blue.1, blue.2]) > 200);
        std::fs::remove_dir_all(&dir).ok();
    }
}
