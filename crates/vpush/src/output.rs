//! Where the commands' results go: an output directory claimed for one run, files written durably.

use std::path::Path;

use anyhow::{Context, Result};
use vpush_core::OutputLock;

/// Claims `dir` (created if missing) for this run: a second run into the same directory fails at once with
/// a message naming the lock, instead of mixing its files with this one's. Held until the value is dropped;
/// the operating system releases it when the process ends, however it ends.
pub fn claim_output(dir: &Path) -> Result<OutputLock> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!(
            "--out {}: is a file, not a directory; name a directory (it is created if missing)",
            dir.display()
        );
    }
    OutputLock::directory(dir)
        .with_context(|| format!("cannot claim the output directory {}", dir.display()))
}

/// Writes a text file durably through a unique temporary name: a crash never leaves half a report.
pub fn write_atomically(path: &Path, text: &str) -> Result<()> {
    vpush_core::write_atomically(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Writes the run's effective configuration (`config.toml`) and its report (`report.json`).
pub fn write_config_and_report(
    dir: &Path,
    config: &crate::config::VpushConfig,
    report: &impl serde::Serialize,
) -> Result<()> {
    write_atomically(&dir.join("config.toml"), &config.to_toml()?)?;
    write_atomically(
        &dir.join("report.json"),
        &serde_json::to_string_pretty(report)?,
    )
}
