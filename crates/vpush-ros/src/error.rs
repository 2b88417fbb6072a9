//! The errors of reading and writing ROS data: each names the topic or the message it is about.

use thiserror::Error;

/// What can go wrong with a recording or a message.
#[derive(Debug, Error)]
pub enum RosError {
    /// A message whose bytes are not the CDR of its type.
    #[error("malformed CDR of {message}: {why}")]
    Cdr {
        /// The message type.
        message: &'static str,
        /// What was wrong, at which byte.
        why: String,
    },
    /// The MCAP file itself.
    #[error("MCAP: {0}")]
    Mcap(String),
    /// A recording without what it needs.
    #[error("{0}")]
    Recording(String),
    /// A topic whose messages cannot be used.
    #[error("topic {topic}: {why}")]
    Topic {
        /// The topic.
        topic: String,
        /// Why.
        why: String,
    },
    /// No transform between two frames at a time.
    #[error("no transform from {from} to {to} at t = {stamp_s:.6} s: {why}")]
    Transform {
        /// The frame looked up.
        from: String,
        /// The frame it is wanted in.
        to: String,
        /// When.
        stamp_s: f64,
        /// Why.
        why: String,
    },
    /// The DDS stack of the live node.
    #[error("DDS: {0}")]
    Dds(String),
    /// A setting out of its range.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// From the map.
    #[error(transparent)]
    Map(#[from] vpush_map::MapError),
    /// Files.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl From<mcap::McapError> for RosError {
    fn from(e: mcap::McapError) -> Self {
        Self::Mcap(e.to_string())
    }
}
