//! Sharded evaluations: `--shard i/n` runs the i-th of n contiguous slices of the scenes and writes a shard
//! file; `vpush eval merge` joins the n shards of one evaluation into exactly the files an unsharded run
//! writes. A shard file carries everything that must agree between shards (kind, git revision, the
//! evaluation's identity: configuration, methods, models; the whole seed range and the shard count), and merge
//! refuses shards that differ in any of it before writing anything.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use anyhow::{bail, Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use vpush_core::{OutputLock, SeedRange};

use crate::output::write_atomically;
use crate::GIT_REV;

/// The format line of a shard file.
const SHARD_FORMAT: &str = "vpush eval shard 1";

/// `--shard i/n`: slice `index` (from 0) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which slice, from 0.
    pub index: u64,
    /// Of how many.
    pub count: u64,
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| format!("'{text}' is not i/n (e.g. 0/4)"))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| format!("'{text}' is not i/n with whole numbers"))
        };
        let (index, count) = (parse(i)?, parse(n)?);
        if count == 0 {
            return Err(format!("'{text}': the shard count must be at least 1"));
        }
        if index >= count {
            return Err(format!(
                "'{text}': the shard index counts from 0 and must be below the count ({count})"
            ));
        }
        Ok(Self { index, count })
    }
}

impl Shard {
    /// The shard file's name in the output directory.
    pub fn file_name(&self) -> String {
        format!("shard-{:05}-of-{:05}.json", self.index, self.count)
    }

    /// This shard's seeds of the whole evaluation's (empty when there are more shards than scenes).
    pub fn seeds(&self, all: &SeedRange) -> Result<Vec<u64>> {
        Ok(all
            .shard(self.index, self.count)?
            .map(|r| r.to_vec())
            .unwrap_or_default())
    }
}

/// One shard's results and what must agree between the shards of one evaluation.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardFile<I, R> {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// `views` or `push`.
    pub kind: String,
    /// The binary's git revision.
    pub git_rev: String,
    /// Configuration, methods and models of the evaluation.
    pub identity: I,
    /// The whole evaluation's seeds: first seed and count.
    pub seeds: [u64; 2],
    /// Which shard: index and count.
    pub shard: [u64; 2],
    /// This shard's wall time, seconds.
    pub wall_s: f64,
    /// Its runs.
    pub runs: R,
}

/// Writes shard `shard` of an evaluation over `all` into `out` (claiming that file alone, so the shards of
/// an array job can share the directory).
pub fn write_shard<I: Serialize, R: Serialize>(
    out: &Path,
    kind: &str,
    shard: Shard,
    all: &SeedRange,
    identity: &I,
    runs: &R,
    wall_s: f64,
) -> Result<PathBuf> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let path = out.join(shard.file_name());
    let _claim = OutputLock::beside(&path)?;
    let file = ShardFile {
        format: SHARD_FORMAT.to_string(),
        kind: kind.to_string(),
        git_rev: GIT_REV.to_string(),
        identity,
        seeds: [all.start(), all.count()],
        shard: [shard.index, shard.count],
        wall_s,
        runs,
    };
    write_atomically(&path, &serde_json::to_string(&file)?)?;
    Ok(path)
}

/// The kind of the shard at `path` (`views` or `push`), read without the rest.
pub fn shard_kind(path: &Path) -> Result<String> {
    #[derive(Deserialize)]
    struct Head {
        format: String,
        kind: String,
    }
    let head: Head = serde_json::from_str(&read(path)?)
        .with_context(|| format!("{} is not a vpush shard file", path.display()))?;
    if head.format != SHARD_FORMAT {
        bail!(
            "{}: format '{}', expected '{SHARD_FORMAT}'",
            path.display(),
            head.format
        );
    }
    Ok(head.kind)
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

/// The shards of one evaluation, read and checked.
pub struct Shards<I, R> {
    /// The git revision they were run at.
    pub git_rev: String,
    /// What they share.
    pub identity: I,
    /// Their runs, in shard order.
    pub runs: Vec<R>,
    /// Their wall times, summed, seconds.
    pub wall_s: f64,
}

/// Shards as the evaluation's whole: every file checked against the first (kind, git revision, identity,
/// seeds, shard count), every index from 0 to n - 1 present once, each shard holding exactly its seeds.
pub fn read_shards<I, R>(
    paths: &[PathBuf],
    kind: &str,
    seeds_of: impl Fn(&R) -> &[u64],
) -> Result<Shards<I, R>>
where
    I: Serialize + DeserializeOwned,
    R: DeserializeOwned,
{
    let mut files: Vec<(PathBuf, ShardFile<I, R>)> = Vec::with_capacity(paths.len());
    for path in paths {
        let file: ShardFile<I, R> = serde_json::from_str(&read(path)?)
            .with_context(|| format!("{} is not a vpush shard file", path.display()))?;
        files.push((path.clone(), file));
    }
    let Some((first_path, first)) = files.first() else {
        bail!("no shard files to merge");
    };
    let identity = serde_json::to_value(&first.identity)?;
    for (path, file) in &files {
        let differs = |what: &str| {
            anyhow::anyhow!(
                "{} and {} are shards of different evaluations: their {what} differ",
                first_path.display(),
                path.display()
            )
        };
        if file.kind != kind {
            bail!(
                "{}: a '{}' shard among '{kind}' shards",
                path.display(),
                file.kind
            );
        }
        if file.git_rev != first.git_rev {
            return Err(differs("git revisions"));
        }
        if file.seeds != first.seeds || file.shard[1] != first.shard[1] {
            return Err(differs("seed ranges or shard counts"));
        }
        if serde_json::to_value(&file.identity)? != identity {
            return Err(differs("configurations, methods or models"));
        }
    }
    let all = SeedRange::new(first.seeds[0], first.seeds[1])?;
    let count = first.shard[1];
    let git_rev = first.git_rev.clone();
    for expected in 0..count {
        match files.iter().filter(|(_, f)| f.shard[0] == expected).count() {
            0 => bail!("shard {expected} of {count} is missing"),
            1 => {}
            times => bail!("shard {expected} of {count} is given {times} times"),
        }
    }
    if let Some((path, file)) = files.iter().find(|(_, f)| f.shard[0] >= count) {
        bail!(
            "{}: shard index {} is not below its count {count}",
            path.display(),
            file.shard[0]
        );
    }
    files.sort_by_key(|(_, f)| f.shard[0]);
    for (path, file) in &files {
        let shard = Shard {
            index: file.shard[0],
            count,
        };
        if seeds_of(&file.runs) != shard.seeds(&all)?.as_slice() {
            bail!(
                "{}: its scenes are not those of shard {}/{count}",
                path.display(),
                shard.index
            );
        }
    }
    let wall_s = files.iter().map(|(_, f)| f.wall_s).sum();
    let mut runs = Vec::with_capacity(files.len());
    let mut identity = None;
    for (_, file) in files {
        identity.get_or_insert(file.identity);
        runs.push(file.runs);
    }
    Ok(Shards {
        git_rev,
        identity: identity.context("no shard files")?,
        runs,
        wall_s,
    })
}

/// The shard files named: files as they are, directories by their `shard-*.json`.
pub fn shard_paths(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .with_context(|| format!("cannot list {}", input.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("shard-") && n.ends_with(".json"))
                })
                .collect();
            if found.is_empty() {
                bail!("{} holds no shard-*.json files", input.display());
            }
            found.sort();
            paths.extend(found);
        } else {
            paths.push(input.clone());
        }
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_is_i_of_n_from_zero_and_nothing_else() {
        assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["3/2", "0/0", "2/2", "a/4", "4", "-1/4", "1/ 0"] {
            let error = bad.parse::<Shard>().expect_err(bad);
            assert!(
                !error.contains('\n') && error.contains(bad.trim()),
                "{error}"
            );
        }
    }

    #[test]
    fn shards_split_the_seeds_into_contiguous_slices_in_order() {
        let all = SeedRange::new(1_000_000, 10).expect("range");
        let slices: Vec<Vec<u64>> = (0..4)
            .map(|index| Shard { index, count: 4 }.seeds(&all).expect("seeds"))
            .collect();
        assert_eq!(slices.concat(), all.to_vec());
        assert!(slices.iter().all(|s| !s.is_empty()));
        let tiny = SeedRange::new(0, 2).expect("range");
        assert!(Shard { index: 0, count: 3 }
            .seeds(&tiny)
            .expect("seeds")
            .is_empty());
    }
}
