//! # vpush-formats: the training-data files
//!
//! Two dataset formats share one framing ([`framing`]: magic, JSON header, records each with a CRC-32):
//! map snapshots for the VAE ([`DatasetWriter`], `vpush-maps/2`) and measured pushes for the push network
//! ([`PushDatasetWriter`], `vpush-pushes/2`). Readers check every checksum and every record's seed against
//! the header, so a damaged or spliced file is refused, not read.

#![warn(missing_docs)]

mod error;
pub mod framing;
mod maps;
mod pushes;
mod view_gains;

pub use error::FormatError;
pub use maps::{DatasetHeader, DatasetReader, DatasetWriter, MapSnapshot, DATASET_MAGIC};
pub use pushes::{PushDatasetHeader, PushDatasetReader, PushDatasetWriter, PUSH_DATASET_MAGIC};
pub use view_gains::{
    ViewGainHeader, ViewGainReader, ViewGainSample, ViewGainStep, ViewGainWriter, LEGACY_WALK_RAYS,
    NO_WALK_RAYS, VIEW_GAIN_MAGIC, WALK_SCORES, WALK_SCORE_NAMES,
};
