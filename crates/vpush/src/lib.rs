//! # vpush: what the command line and the Python package share
//!
//! The `vpush` binary's commands and the `vpush` Python package (`crates/vpush-py`) both start from the one
//! configuration ([`config::VpushConfig`]: the embedded defaults, a TOML file over them, settings over that)
//! and the trained models that ship inside the build ([`shipped`], loaded by [`models`]). They live here, in the
//! library half of this crate, so that neither front end has its own copy.

pub mod config;
pub mod input;
pub mod models;
pub mod shipped;

/// The git revision this build came from ("-dirty" when the tree had uncommitted changes): every result file
/// records it.
pub const GIT_REV: &str = env!("VPUSH_GIT_REV");
