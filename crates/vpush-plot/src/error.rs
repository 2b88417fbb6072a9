//! The errors of drawing.

use thiserror::Error;

/// What can go wrong drawing or writing a picture.
#[derive(Debug, Error)]
pub enum PlotError {
    /// Writing the PNG failed.
    #[error(transparent)]
    Map(#[from] vpush_map::MapError),
    /// The chart could not be drawn.
    #[error("chart: {0}")]
    Draw(String),
}
