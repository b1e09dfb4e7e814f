//! One writer per output: a long command holds an exclusive lock on a
//! small file beside what it writes, so a second `sim collect` (or `bench`
//! shard, or `agent train`) on the same output is refused with a clear
//! message instead of interleaving its files with the first's. The lock is
//! the operating system's (`flock`): it goes with the process, so a killed
//! run never leaves a stale lock for the resumed one to trip over.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Why an output could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds the lock.
    #[error(
        "{output} is in use by another run ({holder}); wait for it to end, or write elsewhere (lock file {path})"
    )]
    Busy {
        /// What was to be written.
        output: PathBuf,
        /// The lock file.
        path: PathBuf,
        /// What the holder wrote into the lock file (its command or its work, and its process id).
        holder: String,
    },
    /// The lock file could not be created or locked.
    #[error("{path}: cannot lock: {source}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// An exclusive lock, held until dropped (or the process ends).
#[derive(Debug)]
pub struct OutputLock {
    _file: File,
    path: PathBuf,
}

impl OutputLock {
    /// Locks `output` (a directory or a file) through the lock file `lock`
    /// (created if missing; its parent must exist). `what` names the
    /// holder in a refusal's message, e.g. `"sim collect"`.
    pub fn acquire(output: &Path, lock: &Path, what: &str) -> Result<Self, LockError> {
        let io = |source| LockError::Io {
            path: lock.to_path_buf(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(lock)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = match holder.trim() {
                    "" => "a process that has not said which".to_string(),
                    h => h.to_string(),
                };
                return Err(LockError::Busy {
                    output: output.to_path_buf(),
                    path: lock.to_path_buf(),
                    holder,
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        write!(file, "{what}, process {}", std::process::id()).map_err(io)?;
        Ok(Self {
            _file: file,
            path: lock.to_path_buf(),
        })
    }

    /// Locks directory `dir` (created if missing) through `dir/.lock`.
    pub fn dir(dir: &Path, what: &str) -> Result<Self, LockError> {
        std::fs::create_dir_all(dir).map_err(|source| LockError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        Self::acquire(dir, &dir.join(".lock"), what)
    }

    /// Locks file `path` through `.<name>.lock` beside it.
    pub fn file(path: &Path, what: &str) -> Result<Self, LockError> {
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        let lock = path.with_file_name(format!(".{name}.lock"));
        if let Some(dir) = lock.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| LockError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        Self::acquire(path, &lock, what)
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_the_same_output_is_refused_and_freed_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("data");
        let first = OutputLock::dir(&out, "sim collect").unwrap();
        let e = OutputLock::dir(&out, "sim collect").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("in use by another run"), "{msg}");
        assert!(msg.contains("sim collect, process"), "{msg}");
        assert!(msg.contains(".lock"), "{msg}");
        drop(first);
        OutputLock::dir(&out, "sim collect").unwrap();
    }

    #[test]
    fn locks_on_different_files_of_one_directory_are_independent() {
        let dir = tempfile::tempdir().unwrap();
        let a = OutputLock::file(&dir.path().join("episodes.shard-0.jsonl"), "bench").unwrap();
        let b = OutputLock::file(&dir.path().join("episodes.shard-1.jsonl"), "bench").unwrap();
        assert_ne!(a.path(), b.path());
        assert!(OutputLock::file(&dir.path().join("episodes.shard-1.jsonl"), "bench").is_err());
    }
}
