//! What the tests that run the `vpush` binary share: which binary, the repository, knobs from the environment.

// Each test file uses its own subset.
#![allow(dead_code)]

pub mod settings;

use std::path::{Path, PathBuf};

/// An environment variable parsed as `T`, or `default`.
pub fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The repository's root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The binary under test: `VPUSH_TEST_BIN` (relative to the repository root unless absolute), or the one
/// cargo built for this test.
pub fn binary() -> PathBuf {
    std::env::var_os("VPUSH_TEST_BIN")
        .map(|p| {
            let p = PathBuf::from(p);
            if p.is_absolute() {
                p
            } else {
                repo_root().join(p)
            }
        })
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_vpush")))
}
