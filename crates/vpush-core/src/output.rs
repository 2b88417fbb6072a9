//! Durable outputs.
//!
//! Every file vpush writes goes through [`AtomicFile`]: the bytes go to a temporary name that no other run
//! or file can share (process id and a counter), are flushed and `fsync`ed, the file is renamed over its
//! final name and the directory is synced. A run killed at any moment leaves either the old file or the new
//! one under the final name, never a torn one; a crash leaves at most a hidden `.*.tmp` file behind.
//!
//! Two runs writing into the same directory would still interleave whole files (one run's `report.json` next
//! to the other's pictures), so a command first claims its output with an [`OutputLock`]: an advisory lock
//! on a lock file, held for the run and released by the operating system when the process ends, however it
//! ends. A second run fails at once with a message naming the lock.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::CoreError;

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A file being written under a temporary name, moved into place by [`AtomicFile::commit`]; dropped
/// without a commit, it is removed and the final name is untouched.
pub struct AtomicFile {
    path: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
}

/// A temporary name beside `path` that no other run or write shares.
fn temporary_name(path: &Path) -> Result<PathBuf, CoreError> {
    let name = path
        .file_name()
        .ok_or_else(|| CoreError::io(path, std::io::Error::other("not a file name")))?;
    Ok(path.with_file_name(format!(
        ".{}.{}-{}.tmp",
        name.to_string_lossy(),
        std::process::id(),
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    )))
}

/// Writes `path` atomically through a writer that insists on a path of its own (a library's `save(path)`):
/// `write` writes the temporary path it is given; the file is then synced and renamed into place.
pub fn write_atomically_with(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), CoreError> {
    let temp = temporary_name(path)?;
    let written = write(&temp).map_err(|why| CoreError::io(path, std::io::Error::other(why)));
    let synced = written.and_then(|()| {
        File::open(&temp)
            .and_then(|f| f.sync_all())
            .map_err(|e| CoreError::io(&temp, e))
    });
    install(synced, &temp, path)
}

/// Moves a synced temporary file over `path` and syncs the directory; on any earlier or later failure the
/// temporary file is removed and the final name keeps what it had.
fn install(synced: Result<(), CoreError>, temp: &Path, path: &Path) -> Result<(), CoreError> {
    let renamed =
        synced.and_then(|()| std::fs::rename(temp, path).map_err(|e| CoreError::io(path, e)));
    if renamed.is_err() {
        let _ = std::fs::remove_file(temp);
    }
    renamed?;
    sync_directory(path)
}

impl AtomicFile {
    /// Starts writing `path` (its directory must exist).
    pub fn create(path: &Path) -> Result<Self, CoreError> {
        let temp = temporary_name(path)?;
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temp)
            .map_err(|e| CoreError::io(&temp, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            temp,
            writer: Some(BufWriter::with_capacity(1 << 16, file)),
        })
    }

    /// Flushes, syncs, renames into place and syncs the directory.
    pub fn commit(mut self) -> Result<(), CoreError> {
        let writer = self
            .writer
            .take()
            .ok_or_else(|| CoreError::io(&self.path, std::io::Error::other("already committed")))?;
        let synced = writer
            .into_inner()
            .map_err(|e| CoreError::io(&self.temp, e.into_error()))
            .and_then(|file| file.sync_all().map_err(|e| CoreError::io(&self.temp, e)));
        install(synced, &self.temp, &self.path)
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.writer {
            Some(w) => w.write(buf),
            None => Err(std::io::Error::other("write after commit")),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.writer {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            // Not committed: the temporary file is garbage. Nothing to do if it is already gone.
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Writes `bytes` to `path` durably and atomically.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), CoreError> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes).map_err(|e| CoreError::io(path, e))?;
    file.commit()
}

/// Makes a rename in `path`'s directory durable.
fn sync_directory(path: &Path) -> Result<(), CoreError> {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        File::open(dir)
            .and_then(|d| d.sync_all())
            .map_err(|e| CoreError::io(dir, e))?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

/// A claim on an output (a directory, or one shard file) for the life of this value.
pub struct OutputLock {
    /// Held open: the advisory lock lives as long as the descriptor.
    _file: File,
}

impl OutputLock {
    /// The name of the lock file inside a claimed directory.
    pub const DIRECTORY_LOCK: &'static str = ".vpush.lock";

    /// Claims directory `dir` (created if missing) for this run.
    pub fn directory(dir: &Path) -> Result<Self, CoreError> {
        std::fs::create_dir_all(dir).map_err(|e| CoreError::io(dir, e))?;
        Self::file(&dir.join(Self::DIRECTORY_LOCK), dir)
    }

    /// Claims `target` (a file that this run will write) through the lock file `target.lock`.
    pub fn beside(target: &Path) -> Result<Self, CoreError> {
        let mut name = target.as_os_str().to_owned();
        name.push(".lock");
        Self::file(Path::new(&name), target)
    }

    fn file(lock_path: &Path, claimed: &Path) -> Result<Self, CoreError> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(lock_path)
            .map_err(|e| CoreError::io(lock_path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(lock_path).unwrap_or_default();
                return Err(CoreError::Locked(format!(
                    "{} is in use by another vpush run ({}); wait for it to finish or choose another output",
                    claimed.display(),
                    holder.trim()
                )));
            }
            Err(TryLockError::Error(e)) => return Err(CoreError::io(lock_path, e)),
        }
        // Who holds it, for the other run's message; the lock itself is the flock, not this text.
        let _ = file.set_len(0);
        let _ = (&file).write_all(format!("pid {}", std::process::id()).as_bytes());
        Ok(Self { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("vpush-core-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        dir
    }

    #[test]
    fn an_uncommitted_file_leaves_the_old_one_and_no_temporary() {
        let dir = scratch("atomic");
        let path = dir.join("report.json");
        write_atomically(&path, b"old").expect("write");
        {
            let mut file = AtomicFile::create(&path).expect("create");
            file.write_all(b"new but torn").expect("write");
        }
        assert_eq!(std::fs::read(&path).expect("read"), b"old");
        let entries = std::fs::read_dir(&dir).expect("list").count();
        assert_eq!(entries, 1, "no temporary file left behind");
        write_atomically(&path, b"new").expect("write");
        assert_eq!(std::fs::read(&path).expect("read"), b"new");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_claimed_directory_cannot_be_claimed_twice_until_released() {
        let dir = scratch("lock");
        let first = OutputLock::directory(&dir).expect("first claim");
        let message = OutputLock::directory(&dir)
            .err()
            .expect("second claim fails")
            .to_string();
        assert!(message.contains("in use by another vpush run"), "{message}");
        drop(first);
        assert!(OutputLock::directory(&dir).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
