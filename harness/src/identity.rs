//! Which driver wrote a results folder.
//!
//! Results are filed by the driver's name (`results/nocrash/sam/`), and a
//! run resumes by skipping the episodes already recorded there. A name can
//! outlive its weights — a shipped network replaced, a run trained on — and
//! a resumed run would then mix two drivers' episodes in one table without
//! a word. So the folder keeps the identity of the driver that wrote it
//! (`driver.txt`: for a network, its checkpoint's and settings' checksums),
//! and a run with another identity is refused before it drives anything.

use std::path::{Path, PathBuf};

/// The file in a results folder that names its driver.
pub const FILE: &str = "driver.txt";

/// A results folder that another driver wrote, or one that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum IdentityError {
    /// I/O.
    #[error("{0}: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// The recorded identity is not this run's.
    #[error(
        "{dir}: its episodes were driven by\n  {recorded}\nnot by this run's\n  {now}\n\
         (the same name, other weights or settings): move the folder away, or file this \
         run elsewhere (bench: --results DIR; Python: results= or name=)"
    )]
    Other {
        /// The results folder.
        dir: PathBuf,
        /// What `driver.txt` says.
        recorded: String,
        /// This run's identity.
        now: String,
    },
}

/// What [`settle`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Settled {
    /// A folder without records: the identity is now recorded.
    New,
    /// The same driver as before.
    Same,
    /// Records from before identities were kept: assumed to be this
    /// driver's, and its identity recorded (the caller says so).
    Adopted,
}

/// Checks that the results folder `dir` was written by the driver
/// `identity` (one line) and records it where nothing is recorded yet.
/// `has_records` says whether the folder holds episodes already; it is
/// asked only where no identity is recorded (to tell [`Settled::New`] from
/// [`Settled::Adopted`]), so that a big folder with one is not read for it.
pub fn settle<E: From<IdentityError>>(
    dir: &Path,
    identity: &str,
    has_records: impl FnOnce() -> Result<bool, E>,
) -> Result<Settled, E> {
    let path = dir.join(FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) if text.trim() == identity.trim() => Ok(Settled::Same),
        Ok(text) => Err(IdentityError::Other {
            dir: dir.to_path_buf(),
            recorded: text.trim().to_string(),
            now: identity.trim().to_string(),
        }
        .into()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // Asked before anything is written: a folder whose records
            // cannot be read gets no identity file either.
            let adopted = has_records()?;
            std::fs::create_dir_all(dir).map_err(|e| IdentityError::Io(dir.to_path_buf(), e))?;
            let line = format!("{}\n", identity.trim());
            sim::fsutil::write_atomic(&path, line.as_bytes())
                .map_err(|e| IdentityError::Io(path.clone(), e))?;
            Ok(if adopted {
                Settled::Adopted
            } else {
                Settled::New
            })
        }
        Err(e) => Err(IdentityError::Io(path, e).into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `has_records` for a folder whose answer is known.
    fn known(records: bool) -> impl FnOnce() -> Result<bool, IdentityError> {
        move || Ok(records)
    }

    #[test]
    fn a_new_folder_records_its_driver_and_accepts_it_again() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("results/nocrash/sam");
        assert_eq!(
            settle(&dir, "mimic abc", known(false)).unwrap(),
            Settled::New
        );
        assert_eq!(
            std::fs::read_to_string(dir.join(FILE)).unwrap(),
            "mimic abc\n"
        );
        assert_eq!(
            settle(&dir, "mimic abc", known(true)).unwrap(),
            Settled::Same
        );
    }

    #[test]
    fn another_driver_under_the_same_name_is_refused_and_nothing_changes() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        settle(dir, "mimic abc", known(false)).unwrap();
        let err = settle(dir, "mimic def", known(true)).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("mimic abc") && msg.contains("mimic def") && msg.contains("--results"),
            "{msg}"
        );
        assert!(msg.contains(&dir.display().to_string()), "{msg}");
        assert_eq!(
            std::fs::read_to_string(dir.join(FILE)).unwrap(),
            "mimic abc\n"
        );
    }

    #[test]
    fn records_from_before_identities_are_adopted() {
        let tmp = tempfile::tempdir().unwrap();
        assert_eq!(
            settle(tmp.path(), "expert", known(true)).unwrap(),
            Settled::Adopted
        );
        assert_eq!(
            settle(tmp.path(), "expert", known(true)).unwrap(),
            Settled::Same
        );
    }
}
