//! Checkpoint generations: the files of one checkpoint, written together and accepted together.
//!
//! A checkpoint of several files (weights, replay buffer, trainer state, log) renamed one after another can
//! be killed between two renames, leaving files of two generations side by side that a resume would mix. So
//! every checkpoint is a directory `gen-<number>` of its own; its `manifest.json` is written last and names
//! every file with its size and CRC-32. A generation without a manifest, or whose files do not match it, is
//! not a checkpoint: [`latest_complete`] skips it (and says so) and falls back to the newest complete one.
//! Older complete generations beyond [`KEEP_GENERATIONS`] are removed after a new one is committed.

use std::path::{Path, PathBuf};

use crate::checksum::crc32_of_file;
use crate::{write_atomically, CoreError};

/// The manifest's file name inside a generation.
pub const MANIFEST: &str = "manifest.json";
/// Complete generations kept: the newest, and one to fall back to.
pub const KEEP_GENERATIONS: usize = 2;

/// A generation being written; [`GenerationWriter::commit`] makes it one.
pub struct GenerationWriter {
    dir: PathBuf,
    number: u64,
}

/// A complete, verified generation.
#[derive(Clone, Debug)]
pub struct Generation {
    /// Its directory.
    pub dir: PathBuf,
    /// Its number (the training step count it was taken at, for example).
    pub number: u64,
}

fn generation_dir(root: &Path, number: u64) -> PathBuf {
    root.join(format!("gen-{number:020}"))
}

fn generation_number(path: &Path) -> Option<u64> {
    path.file_name()?
        .to_str()?
        .strip_prefix("gen-")?
        .parse()
        .ok()
}

impl GenerationWriter {
    /// Starts generation `number` under `root` (an unfinished one of the same number is discarded).
    pub fn begin(root: &Path, number: u64) -> Result<Self, CoreError> {
        let dir = generation_dir(root, number);
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| CoreError::io(&dir, e))?;
        }
        std::fs::create_dir_all(&dir).map_err(|e| CoreError::io(&dir, e))?;
        Ok(Self { dir, number })
    }

    /// The directory to write this generation's files into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes the manifest over every file now in the directory, then removes older generations beyond
    /// [`KEEP_GENERATIONS`].
    pub fn commit(self) -> Result<Generation, CoreError> {
        let mut names: Vec<String> = list(&self.dir)?
            .into_iter()
            .filter_map(|p| p.file_name().and_then(|n| n.to_str()).map(str::to_owned))
            .filter(|n| n != MANIFEST && !n.starts_with('.'))
            .collect();
        names.sort();
        let mut files = Vec::new();
        for name in names {
            let path = self.dir.join(&name);
            let bytes = std::fs::metadata(&path)
                .map_err(|e| CoreError::io(&path, e))?
                .len();
            let crc32 = crc32_of_file(&path)?;
            files.push(ManifestFile { name, bytes, crc32 });
        }
        let manifest = serde_json::to_string_pretty(&Manifest {
            generation: self.number,
            files,
        })
        .map_err(|e| CoreError::io(&self.dir, std::io::Error::other(e)))?;
        write_atomically(&self.dir.join(MANIFEST), manifest.as_bytes())?;
        let root = self.dir.parent().unwrap_or(Path::new("."));
        prune(root, self.number)?;
        Ok(Generation {
            dir: self.dir,
            number: self.number,
        })
    }
}

fn list(dir: &Path) -> Result<Vec<PathBuf>, CoreError> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| CoreError::io(dir, e))? {
        out.push(entry.map_err(|e| CoreError::io(dir, e))?.path());
    }
    Ok(out)
}

/// Generation directories under `root`, newest first.
fn generations(root: &Path) -> Result<Vec<(u64, PathBuf)>, CoreError> {
    if !root.exists() {
        return Ok(Vec::new());
    }
    let mut found: Vec<(u64, PathBuf)> = list(root)?
        .into_iter()
        .filter_map(|p| generation_number(&p).map(|n| (n, p)))
        .collect();
    found.sort_by_key(|g| std::cmp::Reverse(g.0));
    Ok(found)
}

fn prune(root: &Path, newest: u64) -> Result<(), CoreError> {
    let mut complete = 0;
    for (number, dir) in generations(root)? {
        if number > newest {
            continue;
        }
        // A manifest marks a generation as finished; checksumming every older one (replay buffers of tens of
        // megabytes) at each checkpoint would be wasted work, and a resume verifies what it reads anyway.
        if complete < KEEP_GENERATIONS && dir.join(MANIFEST).exists() {
            complete += 1;
            continue;
        }
        std::fs::remove_dir_all(&dir).map_err(|e| CoreError::io(&dir, e))?;
    }
    Ok(())
}

/// Checks a generation against its manifest: every named file present with its size and CRC-32, and no
/// manifest means an unfinished generation.
pub fn verify(dir: &Path) -> Result<(), String> {
    let manifest_path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&manifest_path).map_err(|_| {
        "no manifest: the checkpoint was interrupted while it was written".to_string()
    })?;
    let entries = parse_manifest(&text).ok_or_else(|| "the manifest is malformed".to_string())?;
    if entries.is_empty() {
        return Err("the manifest names no files".into());
    }
    for (name, bytes, crc) in entries {
        let path = dir.join(&name);
        let actual_bytes = std::fs::metadata(&path)
            .map_err(|_| format!("{name} is missing"))?
            .len();
        if actual_bytes != bytes {
            return Err(format!(
                "{name} has {actual_bytes} bytes, the manifest says {bytes}"
            ));
        }
        let actual_crc = crc32_of_file(&path).map_err(|e| e.to_string())?;
        if actual_crc != crc {
            return Err(format!(
                "{name} does not match its checksum: another generation's file or a damaged one"
            ));
        }
    }
    Ok(())
}

/// What a generation's `manifest.json` holds.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    generation: u64,
    files: Vec<ManifestFile>,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    name: String,
    bytes: u64,
    crc32: u32,
}

/// `(name, bytes, crc32)` of every file of a manifest; names that leave the directory are refused.
fn parse_manifest(text: &str) -> Option<Vec<(String, u64, u32)>> {
    let manifest: Manifest = serde_json::from_str(text).ok()?;
    let inside = |n: &str| !(n.is_empty() || n.contains(['/', '\\']) || n.contains(".."));
    manifest
        .files
        .into_iter()
        .map(|f| inside(&f.name).then_some((f.name, f.bytes, f.crc32)))
        .collect()
}

/// The newest complete generation under `root`, with a note for every newer one that was skipped (so the
/// caller can say why it resumes from an older step); `None` when there is no complete generation.
pub fn latest_complete(root: &Path) -> Result<(Option<Generation>, Vec<String>), CoreError> {
    let mut skipped = Vec::new();
    for (number, dir) in generations(root)? {
        match verify(&dir) {
            Ok(()) => return Ok((Some(Generation { dir, number }), skipped)),
            Err(why) => skipped.push(format!("{}: {why}", dir.display())),
        }
    }
    Ok((None, skipped))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("vpush-gen-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn write_generation(root: &Path, number: u64, payload: &[u8]) -> Generation {
        let writer = GenerationWriter::begin(root, number).expect("begin");
        std::fs::write(writer.dir().join("agent.bin"), payload).expect("write");
        std::fs::write(writer.dir().join("state.json"), b"{}").expect("write");
        writer.commit().expect("commit")
    }

    #[test]
    fn a_generation_without_manifest_is_skipped_for_the_previous_one() {
        let root = scratch("fallback");
        write_generation(&root, 10, b"ten");
        let unfinished = GenerationWriter::begin(&root, 20).expect("begin");
        std::fs::write(unfinished.dir().join("agent.bin"), b"twenty").expect("write");
        let (latest, skipped) = latest_complete(&root).expect("lists");
        assert_eq!(latest.map(|g| g.number), Some(10));
        assert_eq!(skipped.len(), 1);
        assert!(skipped[0].contains("no manifest"), "{skipped:?}");
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a_file_from_another_generation_is_refused() {
        let root = scratch("mixed");
        let older = write_generation(&root, 10, b"ten");
        let newer = write_generation(&root, 20, b"twenty");
        std::fs::copy(older.dir.join("agent.bin"), newer.dir.join("agent.bin")).expect("copy");
        let why = verify(&newer.dir).expect_err("mixed generation");
        assert!(why.contains("agent.bin"), "{why}");
        let (latest, _) = latest_complete(&root).expect("lists");
        assert_eq!(latest.map(|g| g.number), Some(10));
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn only_the_newest_complete_generations_are_kept() {
        let root = scratch("prune");
        for n in [1, 2, 3, 4] {
            write_generation(&root, n, &[n as u8]);
        }
        let numbers: Vec<u64> = generations(&root)
            .expect("lists")
            .iter()
            .map(|g| g.0)
            .collect();
        assert_eq!(numbers, vec![4, 3]);
        let _ = std::fs::remove_dir_all(&root);
    }
}
