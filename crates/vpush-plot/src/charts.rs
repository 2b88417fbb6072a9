//! Charts of evaluations and training runs, drawn with `plotters` into an RGB buffer and written as PNG.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::PlotError;

/// The font every chart uses, registered once from the embedded DejaVu Sans.
pub(crate) const FONT: &str = "sans-serif";

fn register_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Draw("the embedded font cannot be read".into()))
    }
}

pub(crate) fn draw_error<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// Draws into a white `width x height` picture with `draw`, then writes it as PNG.
pub(crate) fn render(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    register_font()?;
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        draw(&root)?;
        root.present().map_err(draw_error)?;
    }
    let image = image::RgbImage::from_raw(width, height, pixels)
        .ok_or_else(|| PlotError::Draw("chart buffer of the wrong size".into()))?;
    Ok(vpush_map::export::write_png_atomically(&image, path)?)
}

/// The colours of methods, in order (a colour-blind-safe qualitative palette).
pub(crate) const PALETTE: [RGBColor; 10] = [
    RGBColor(0, 114, 178),
    RGBColor(230, 159, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(213, 94, 0),
    RGBColor(0, 0, 0),
    RGBColor(140, 86, 75),
    RGBColor(148, 103, 189),
];

/// The planners and scorers vpush knows, each with its own colour in every chart whatever the order they ran in.
const KNOWN_METHODS: [&str; PALETTE.len()] = [
    "random",
    "rse",
    "gmc",
    "learned",
    "learned-blind",
    "oracle",
    "paper",
    "paper-blind",
    "lookahead",
    "learned+lookahead",
];

/// The palette index of a method: its own for the methods vpush knows, else one from its name, so a method
/// keeps its colour between runs.
pub fn method_colour(name: &str) -> usize {
    KNOWN_METHODS
        .iter()
        .position(|m| *m == name)
        .unwrap_or_else(|| name.bytes().map(usize::from).sum::<usize>() % PALETTE.len())
}

/// One bar: a method's mean with its standard error.
pub struct Bar<'a> {
    /// The method.
    pub label: &'a str,
    /// The mean.
    pub mean: f64,
    /// Its standard error (the whisker's half length).
    pub se: f64,
}

/// Bars of means with standard-error whiskers, one per method, each labelled with its name and value.
pub fn bar_chart(
    path: &Path,
    title: &str,
    y_label: &str,
    bars: &[Bar<'_>],
) -> Result<(), PlotError> {
    let width = (160 + 130 * bars.len().max(1) as u32).max(480);
    render(path, (width, 440), |root| {
        draw_bars(root, title, y_label, bars)
    })
}

/// [`bar_chart`] into an area of a larger figure.
pub(crate) fn draw_bars(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    y_label: &str,
    bars: &[Bar<'_>],
) -> Result<(), PlotError> {
    let top = bars.iter().map(|b| b.mean + b.se).fold(1.0, f64::max);
    let y_max = (top * 1.1 / 10.0).ceil() * 10.0;
    let n = bars.len().max(1);
    let centred = |size: u32| {
        TextStyle::from((FONT, size).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom))
    };
    let name_of = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            bars.get(i as usize)
                .map_or(String::new(), |b| b.label.to_string())
        } else {
            String::new()
        }
    };
    {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(-0.5f64..n as f64 - 0.5, 0f64..y_max)
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(2 * n + 1)
            .x_label_formatter(&name_of)
            .y_desc(y_label)
            .label_style((FONT, 14))
            .draw()
            .map_err(draw_error)?;
        for (i, bar) in bars.iter().enumerate() {
            let (x, colour) = (i as f64, PALETTE[method_colour(bar.label)]);
            let mean = bar.mean.max(0.0);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.35, 0.0), (x + 0.35, mean)],
                    colour.mix(0.85).filled(),
                )))
                .map_err(draw_error)?;
            let whisker = [
                (x - 0.08, bar.mean + bar.se),
                (x + 0.08, bar.mean + bar.se),
                (x, bar.mean + bar.se),
                (x, (bar.mean - bar.se).max(0.0)),
                (x - 0.08, (bar.mean - bar.se).max(0.0)),
                (x + 0.08, (bar.mean - bar.se).max(0.0)),
            ];
            chart
                .draw_series(std::iter::once(PathElement::new(
                    whisker.to_vec(),
                    BLACK.stroke_width(2),
                )))
                .map_err(draw_error)?;
            let value = format!("{:.1} ± {:.1}", bar.mean, bar.se);
            chart
                .draw_series(std::iter::once(Text::new(
                    value,
                    (x, bar.mean + bar.se + 0.02 * y_max),
                    centred(13),
                )))
                .map_err(draw_error)?;
        }
        Ok(())
    }
}

/// One point of a trade-off: a method's means and standard errors on both axes.
pub struct TradeOffPoint<'a> {
    /// The method.
    pub label: &'a str,
    /// Which palette colour (points of one method share it).
    pub series: usize,
    /// Mean and standard error along x.
    pub x: (f64, f64),
    /// Mean and standard error along y.
    pub y: (f64, f64),
}

/// Points with standard-error whiskers on both axes, each labelled.
pub fn trade_off_chart(
    path: &Path,
    title: &str,
    (x_label, y_label): (&str, &str),
    points: &[TradeOffPoint<'_>],
) -> Result<(), PlotError> {
    let nice = |v: f64, step: f64| ((v / step).ceil() * step).max(step);
    let x_max = nice(
        points.iter().map(|p| p.x.0 + p.x.1).fold(0.0, f64::max),
        0.05,
    );
    let y_max = nice(
        points.iter().map(|p| p.y.0 + p.y.1).fold(0.0, f64::max),
        10.0,
    );
    let y_min = points.iter().map(|p| p.y.0 - p.y.1).fold(0.0, f64::min);
    render(path, (720, 520), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..x_max * 1.15, y_min.floor()..y_max)
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT, 14))
            .draw()
            .map_err(draw_error)?;
        for p in points {
            let colour = PALETTE[p.series % PALETTE.len()];
            let style = colour.stroke_width(2);
            let ((x, sx), (y, sy)) = (p.x, p.y);
            chart
                .draw_series(std::iter::once(ErrorBar::new_vertical(
                    x,
                    y - sy,
                    y,
                    y + sy,
                    style,
                    8,
                )))
                .map_err(draw_error)?;
            chart
                .draw_series(std::iter::once(ErrorBar::new_horizontal(
                    y,
                    x - sx,
                    x,
                    x + sx,
                    style,
                    8,
                )))
                .map_err(draw_error)?;
            chart
                .draw_series(std::iter::once(Circle::new((x, y), 4, colour.filled())))
                .map_err(draw_error)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    p.label.to_string(),
                    (x + 0.01 * x_max, y + 0.03 * (y_max - y_min)),
                    (FONT, 13).into_font().color(&colour),
                )))
                .map_err(draw_error)?;
        }
        Ok(())
    })
}

/// One learning curve: points `(x, y)` in x order.
pub struct Curve<'a> {
    /// The panel's title (what y is).
    pub title: &'a str,
    /// The points.
    pub points: Vec<(f64, f64)>,
}

/// Curves in panels stacked vertically, sharing the x axis label.
pub fn curves_chart(path: &Path, x_label: &str, curves: &[Curve<'_>]) -> Result<(), PlotError> {
    let panels = curves.len().max(1);
    render(path, (760, 300 * panels as u32), |root| {
        for (area, curve) in root.split_evenly((panels, 1)).iter().zip(curves) {
            let finite: Vec<(f64, f64)> = curve
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            let x_max = finite.iter().map(|p| p.0).fold(1.0, f64::max);
            let (lo, hi) = finite
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p.1), hi.max(p.1))
                });
            let (lo, hi) = if !lo.is_finite() || hi - lo < 1e-9 {
                (lo.min(0.0) - 1.0, hi.max(0.0) + 1.0)
            } else {
                (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
            };
            let mut chart = ChartBuilder::on(area)
                .caption(curve.title, (FONT, 16))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(60)
                .build_cartesian_2d(0f64..x_max, lo..hi)
                .map_err(draw_error)?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .label_style((FONT, 13))
                .draw()
                .map_err(draw_error)?;
            chart
                .draw_series(LineSeries::new(finite, PALETTE[0].stroke_width(2)))
                .map_err(draw_error)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn non_white_pixels(path: &Path) -> usize {
        let image = image::open(path).expect("png").to_rgb8();
        image.pixels().filter(|p| p.0 != [255, 255, 255]).count()
    }

    #[test]
    fn every_chart_draws_axes_and_data_even_with_degenerate_values() {
        let dir = std::env::temp_dir().join(format!("vpush-charts-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let bars = [
            Bar {
                label: "random",
                mean: 22.3,
                se: 0.9,
            },
            Bar {
                label: "gmc",
                mean: 30.7,
                se: 0.8,
            },
        ];
        bar_chart(&dir.join("bars.png"), "entropy reduction", "[%]", &bars).expect("bars");
        let points = [TradeOffPoint {
            label: "random 5 cm",
            series: 0,
            x: (0.1, 0.01),
            y: (5.0, 1.0),
        }];
        trade_off_chart(&dir.join("trade.png"), "trade-off", ("m", "%"), &points)
            .expect("trade-off");
        let curves = [
            Curve {
                title: "return",
                points: vec![(0.0, 1.0), (10.0, 2.0)],
            },
            Curve {
                title: "nothing yet",
                points: vec![(f64::NAN, 1.0)],
            },
        ];
        curves_chart(&dir.join("curves.png"), "steps", &curves).expect("curves");
        for name in ["bars.png", "trade.png", "curves.png"] {
            assert!(
                non_white_pixels(&dir.join(name)) > 2000,
                "{name} is nearly empty"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
