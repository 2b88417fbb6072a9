//! The errors of reading and writing dataset files.

use thiserror::Error;

/// What can be wrong with a dataset file, or with what is written into one.
#[derive(Debug, Error)]
pub enum FormatError {
    /// The file does not start with the format's magic bytes.
    #[error("not a vpush {what} (bad magic)")]
    BadMagic {
        /// The format.
        what: String,
    },
    /// The header cannot be written or read.
    #[error("{0}")]
    Header(String),
    /// The file ends inside a record.
    #[error("{what}: truncated record")]
    Truncated {
        /// The format.
        what: String,
    },
    /// A record's bytes do not match the CRC-32 stored after them.
    #[error("{what}: a record does not match its checksum (the file is damaged)")]
    Checksum {
        /// The format.
        what: String,
    },
    /// A record's seed lies outside the header's range (a spliced file).
    #[error("{what}: a record has seed {seed}, outside the header's range [{}, {})", range[0], range[1])]
    SeedOutsideHeader {
        /// The format.
        what: String,
        /// The record's seed.
        seed: u64,
        /// The header's `[start, end)`.
        range: [u64; 2],
    },
    /// A record or header that does not fit the format.
    #[error("{0}")]
    Invalid(String),
    /// Reading or writing failed.
    #[error("dataset: {0}")]
    Io(#[from] std::io::Error),
    /// From the push stage (a push map that does not fit its geometry).
    #[error(transparent)]
    Push(#[from] vpush_push::PushError),
}
