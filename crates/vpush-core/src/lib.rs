//! # vpush-core: what every stage shares
//!
//! The small, dependency-free rules that make vpush hard to break, in one place so that every crate applies
//! them the same way:
//!
//! - [`setting`]: range checks for configuration values. Every numeric setting of vpush is finite and lies
//!   in a stated interval, checked once when the configuration is built; the interval is part of the message.
//! - [`seeds`]: seed ranges and shards with checked arithmetic (no wrap in release builds), iterated lazily.
//! - [`memory`]: estimates of large allocations, refused with the estimate before they are attempted.
//! - [`output`]: durable outputs: unique temporary names, `fsync` of file and directory, rename into place;
//!   and the lock that claims an output directory or shard for one run.
//! - [`checksum`]: the CRC-32 that dataset shards and checkpoint generations carry.
//! - [`stats`]: means, standard errors, percentiles and the paired t-test that every summary uses.

#![warn(missing_docs)]

pub mod checksum;
pub mod cpu;
mod error;
pub mod generation;
pub mod memory;
pub mod output;
pub mod seeds;
pub mod setting;
pub mod stats;

pub use error::CoreError;
pub use memory::{check_allocation, filled};
pub use output::{write_atomically, write_atomically_with, AtomicFile, OutputLock};
pub use seeds::SeedRange;
pub use setting::SettingError;
