//! The models shipped in the repository's `models/`, embedded in the binary so that `vpush` finds them wherever
//! it runs (an installed binary, another working directory). The loaders read model directories, so an
//! embedded model is written once into a cache directory named by its checksum, and read from there; a
//! directory given on the command line is used as it is.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// A model that ships with vpush.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shipped {
    /// The learned viewpoint planner (`models/learned`).
    ViewGain,
    /// The paper's VAE + TQC agent (`models/paper`).
    Paper,
    /// The push network (`models/push`).
    Push,
}

type Files = &'static [(&'static str, &'static [u8])];

macro_rules! model_files {
    ($dir:literal: $($file:literal),+) => {
        &[$(($file, include_bytes!(concat!("../../../models/", $dir, "/", $file)))),+]
    };
}

impl Shipped {
    /// Its directory under `models/` and the cache.
    pub fn name(self) -> &'static str {
        match self {
            Self::ViewGain => "learned",
            Self::Paper => "paper",
            Self::Push => "push",
        }
    }

    /// The command-line flag that names another directory of this kind.
    pub fn flag(self) -> &'static str {
        match self {
            Self::ViewGain => "--model",
            Self::Paper => "--paper-model",
            Self::Push => "--push-model",
        }
    }

    /// The file a model directory of this kind must hold (its manifest).
    pub fn manifest(self) -> &'static str {
        match self {
            Self::ViewGain => "view-gain.json",
            Self::Paper => "learned.json",
            Self::Push => "push.json",
        }
    }

    /// The command that writes a model directory of this kind.
    pub fn trained_by(self) -> &'static str {
        match self {
            Self::ViewGain => "vpush train views",
            Self::Paper => "vpush train agent",
            Self::Push => "vpush train push",
        }
    }

    /// The embedded files: the manifests, weights and records a model directory's checksums cover
    /// ([`crate::models::ModelFiles`]).
    fn files(self) -> Files {
        match self {
            Self::ViewGain => {
                model_files!(
                    "learned": "view-gain.json", "view-gain.safetensors", "dataset.json", "ranker.json",
                    "ranker-dataset.json"
                )
            }
            Self::Paper => model_files!(
                "paper": "learned.json", "actor.safetensors", "vae.safetensors", "run.json"
            ),
            Self::Push => model_files!("push": "push.json", "push.safetensors"),
        }
    }
}

/// The model directory to load: `given` when there is one (it must hold the kind's manifest), else the
/// shipped model, written into the cache on first use.
pub fn model_dir(given: Option<&Path>, shipped: Shipped) -> Result<PathBuf> {
    match given {
        Some(dir) => {
            let manifest = dir.join(shipped.manifest());
            if !manifest.is_file() {
                bail!(
                    "{} {}: no {} there (tried {}); pass a directory written by `{}`, or leave {} out for the shipped model",
                    shipped.flag(),
                    dir.display(),
                    shipped.manifest(),
                    manifest.display(),
                    shipped.trained_by(),
                    shipped.flag()
                );
            }
            Ok(dir.to_path_buf())
        }
        None => extract_into(&cache_root(), shipped),
    }
}

/// Where extracted models go: `$VPUSH_CACHE_DIR`, else `$XDG_CACHE_HOME/vpush`, else `~/.cache/vpush`, else
/// the system's temporary directory.
fn cache_root() -> PathBuf {
    let var = |name: &str| {
        std::env::var_os(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("VPUSH_CACHE_DIR")
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("vpush")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("vpush")))
        .unwrap_or_else(|| std::env::temp_dir().join("vpush-cache"))
}

/// Writes the shipped model into `<root>/models/<name>-<crc32>` unless it is there already, complete. The
/// files go into a private directory first and are renamed into place, so a reader never sees half a model
/// and two processes extracting at once both end with the same files.
fn extract_into(root: &Path, shipped: Shipped) -> Result<PathBuf> {
    let files = shipped.files();
    let mut crc = vpush_core::checksum::Crc32::new();
    for (name, bytes) in files {
        crc.update(name.as_bytes());
        crc.update(bytes);
    }
    let models = root.join("models");
    let dir = models.join(format!("{}-{:08x}", shipped.name(), crc.value()));
    let complete = |dir: &Path| {
        files.iter().all(|(name, bytes)| {
            std::fs::metadata(dir.join(name)).is_ok_and(|m| m.len() == bytes.len() as u64)
        })
    };
    if complete(&dir) {
        return Ok(dir);
    }
    let staging = models.join(format!(".{}-{}", shipped.name(), std::process::id()));
    let write = || -> std::io::Result<()> {
        std::fs::create_dir_all(&staging)?;
        for (name, bytes) in files {
            std::fs::write(staging.join(name), bytes)?;
        }
        Ok(())
    };
    write().with_context(|| {
        format!(
            "cannot write the shipped {} model into {} (set VPUSH_CACHE_DIR to a writable directory, or pass {})",
            shipped.name(),
            staging.display(),
            shipped.flag()
        )
    })?;
    if std::fs::rename(&staging, &dir).is_err() {
        // Another process put it there first; ours is the same and goes.
        let _ = std::fs::remove_dir_all(&staging);
    }
    if !complete(&dir) {
        bail!(
            "the shipped {} model in {} is incomplete; remove that directory and run again",
            shipped.name(),
            dir.display()
        );
    }
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_given_directory_without_its_manifest_is_an_error_naming_flag_and_path() {
        let dir = std::env::temp_dir().join("vpush-shipped-missing");
        let e = model_dir(Some(&dir), Shipped::Push)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--push-model "), "{e}");
        assert!(
            e.contains("push.json") && e.contains("vpush train push"),
            "{e}"
        );
        assert_eq!(e.lines().count(), 1, "{e}");
    }

    #[test]
    fn the_shipped_models_extract_once_and_match_the_repository() {
        let root = std::env::temp_dir().join(format!("vpush-shipped-{}", std::process::id()));
        for kind in [Shipped::ViewGain, Shipped::Paper, Shipped::Push] {
            let dir = extract_into(&root, kind).unwrap();
            assert!(dir.starts_with(&root));
            for (name, bytes) in kind.files() {
                let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("../../models")
                    .join(kind.name())
                    .join(name);
                assert_eq!(
                    std::fs::read(dir.join(name)).unwrap(),
                    std::fs::read(repo).unwrap()
                );
                assert_eq!(std::fs::read(dir.join(name)).unwrap().len(), bytes.len());
            }
            assert_eq!(
                extract_into(&root, kind).unwrap(),
                dir,
                "a second call reuses it"
            );
        }
        let _ = std::fs::remove_dir_all(&root);
    }
}
