//! Reading what the user hands in: files of bounded size, so a wrong path cannot exhaust memory.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// Reads a text file of at most `max_bytes` (a larger one is refused before it is read into memory).
pub fn read_bounded(path: &Path, max_bytes: u64, what: &str) -> Result<String> {
    let bytes = std::fs::metadata(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?
        .len();
    if bytes > max_bytes {
        bail!(
            "{what} {} has {bytes} bytes, more than the {max_bytes} a {what} file may have",
            path.display()
        );
    }
    std::fs::read_to_string(path).with_context(|| format!("cannot read {what} {}", path.display()))
}

/// Expands directories into their files with extension `ext` (`vpmaps`, `vppush`), sorted.
pub fn dataset_files(inputs: &[PathBuf], ext: &str) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .with_context(|| format!("cannot read {}", input.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == ext))
                .collect();
            found.sort();
            files.extend(found);
        } else if input.exists() {
            files.push(input.clone());
        } else {
            bail!("{} does not exist", input.display());
        }
    }
    if files.is_empty() {
        bail!("no .{ext} files in {inputs:?}; record some with `vpush dataset`");
    }
    Ok(files)
}

/// Parses a seed from the command line: a whole number from 0 to 2^64 - 1. Without it clap reads `-1` as an
/// unknown flag ("unexpected argument '-1'").
pub fn parse_seed(text: &str) -> std::result::Result<u64, String> {
    text.trim().parse::<u64>().map_err(|_| {
        format!(
            "'{text}' is not a seed: seeds are whole numbers from 0 to {}",
            u64::MAX
        )
    })
}
