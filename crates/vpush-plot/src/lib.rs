//! # vpush-plot: pictures for people
//!
//! Top views of a map's occupancy, height and labels, depth images, and the charts of evaluations and
//! training runs. Map pictures are pixel images with a legend ([`Canvas`]); charts are drawn with `plotters`
//! (axes with ticks and labels, legends) in an embedded DejaVu Sans, so they look the same on every machine.
//! Every picture is written atomically as PNG.

#![warn(missing_docs)]

mod canvas;
mod charts;
mod error;
mod lines;
pub mod map_pictures;
mod reconstructions;

pub use canvas::{ramp, Canvas, Colour, TURBO, VIRIDIS};
pub use charts::{
    bar_chart, curves_chart, method_colour, trade_off_chart, Bar, Curve, TradeOffPoint,
};
pub use error::PlotError;
pub use lines::{
    bars_and_lines_chart, line_chart, reliability_chart, LinePanel, ReliabilityPoint, Series,
};
pub use reconstructions::reconstruction_picture;
