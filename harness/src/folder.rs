//! A results folder opened for a run to drive into: its records so far
//! (every shard's file), the driver that wrote it checked, this machine
//! listed.
//!
//! `bench` and the Python package (`samdrive.bench.run`) both drive into
//! `results/<suite>/<name>/`. Each did these steps on its own, and the
//! Python one skipped the identity check, so two Python policies run
//! under one name would have mixed their episodes in one table. One
//! function now does them for both, in the same order.

use std::path::Path;

use crate::identity::{self, IdentityError, Settled};
use crate::machine::{self, Machine, MachinesError};
use crate::record::{EpisodeSpec, RecordError, Results};
use crate::shard::{self, Shard};

/// A results folder ready to drive into.
pub struct Folder {
    /// The results file this run appends to, with every shard's records
    /// marked done.
    pub results: Results,
    /// Episodes of the plan not recorded yet.
    pub todo: usize,
    /// What the identity check found ([`Settled::Adopted`]: records from
    /// before identities were kept, now taken to be this driver's; the
    /// caller says so).
    pub settled: Settled,
    /// The machines that drove into the folder before, when this one is
    /// new to it (the caller says so for a network, whose arithmetic may
    /// differ between CPUs); empty otherwise.
    pub machines_before: Vec<String>,
}

/// Why a results folder cannot be driven into.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// Its records cannot be read.
    #[error(transparent)]
    Records(#[from] RecordError),
    /// Another driver wrote it, or its `driver.txt` cannot be read.
    #[error(transparent)]
    Identity(#[from] IdentityError),
    /// Its `machines.txt` cannot be read or written.
    #[error(transparent)]
    Machines(#[from] MachinesError),
}

/// Opens `dir` for the episodes `specs` of shard `part` (or of an
/// unsharded run) driven by `identity` on `machine`: refuses a folder
/// another driver wrote, records the identity where none is, and lists
/// the machine when something is left to drive.
pub fn open(
    dir: &Path,
    part: Option<Shard>,
    specs: &[EpisodeSpec],
    identity: &str,
    machine: &Machine,
) -> Result<Folder, FolderError> {
    // The identity first, so that a run refused leaves no file of its own
    // in the other driver's folder.
    let settled = identity::settle(dir, identity, || -> Result<bool, FolderError> {
        Ok(!shard::read_all(dir)?.is_empty())
    })?;
    let results = shard::open_results(dir, part)?;
    let todo = specs.iter().filter(|s| !results.has(&s.key)).count();
    let machines_before = if todo > 0 {
        machine::note(dir, machine, results.records.len())?
    } else {
        Vec::new()
    };
    Ok(Folder {
        results,
        todo,
        settled,
        machines_before,
    })
}

impl Folder {
    /// What to tell the user when the identity check adopted older
    /// records for `identity` (the same words from `bench` and Python).
    pub fn adopted_note(&self, dir: &Path, identity: &str) -> Option<String> {
        (self.settled == Settled::Adopted).then(|| {
            format!(
                "{}: no record of which driver wrote its episodes; taken to be this one \
                 ({identity}), and recorded in {}",
                dir.display(),
                identity::FILE
            )
        })
    }

    /// What to tell the user when `machine` is new to a folder that other
    /// machines drove into: a network's episodes can differ between CPUs.
    pub fn machines_note(&self, dir: &Path, machine: &Machine) -> Option<String> {
        (!self.machines_before.is_empty()).then(|| {
            format!(
                "{}: its episodes so far were driven on\n  {}\nand this run drives on\n  \
                 {machine}\n(a network's episodes can differ between CPUs; listed in {})",
                dir.display(),
                self.machines_before.join("\n  "),
                machine::FILE
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::fixture::{ended, spec};

    fn machine(cpu: &str) -> Machine {
        Machine {
            cpu: cpu.into(),
            family_model: None,
            cores: 2,
            isa: vec!["avx2"],
        }
    }

    #[test]
    fn a_new_folder_records_driver_and_machine_and_counts_the_plan() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("nocrash/policy");
        let specs = [spec(0), spec(1)];
        let f = open(&dir, None, &specs, "python a.Policy", &machine("A")).unwrap();
        assert_eq!((f.todo, f.settled), (2, Settled::New));
        assert!(f.machines_before.is_empty());
        let listed = std::fs::read_to_string(dir.join(machine::FILE)).unwrap();
        assert_eq!(listed.lines().count(), 1, "{listed}");
        assert_eq!(
            std::fs::read_to_string(dir.join(identity::FILE)).unwrap(),
            "python a.Policy\n"
        );
        // Opened again on another machine (the first run's lock on its
        // results file let go): the first machine is named.
        drop(f);
        let f = open(&dir, None, &specs, "python a.Policy", &machine("B")).unwrap();
        assert_eq!(f.settled, Settled::Same);
        assert_eq!(f.machines_before.len(), 1);
        assert!(
            f.machines_before[0].contains('A'),
            "{:?}",
            f.machines_before
        );
    }

    #[test]
    fn records_without_an_identity_are_adopted_once() {
        let tmp = tempfile::tempdir().unwrap();
        let specs = [spec(0), spec(1)];
        // Recorded before identities were kept: episodes, no driver.txt.
        let old = Results::open(&tmp.path().join("episodes.jsonl")).unwrap();
        old.append(&ended(&specs[0], 50.0)).unwrap();
        drop(old);
        let f = open(tmp.path(), None, &specs, "python a.Policy", &machine("A")).unwrap();
        assert_eq!((f.todo, f.settled), (1, Settled::Adopted));
        assert!(f.adopted_note(tmp.path(), "python a.Policy").is_some());
        drop(f);
        let f = open(tmp.path(), None, &specs, "python a.Policy", &machine("A")).unwrap();
        assert_eq!((f.todo, f.settled), (1, Settled::Same));
        assert!(f.adopted_note(tmp.path(), "python a.Policy").is_none());
    }

    #[test]
    fn unreadable_records_without_an_identity_get_none() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("episodes.jsonl"), "{not a record\n").unwrap();
        let err = open(
            tmp.path(),
            None,
            &[spec(0)],
            "python a.Policy",
            &machine("A"),
        )
        .err()
        .expect("refused");
        assert!(matches!(err, FolderError::Records(_)), "{err}");
        // Not adopted by a driver that never read them.
        assert!(!tmp.path().join(identity::FILE).exists());
    }

    #[test]
    fn another_driver_under_the_same_name_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let specs = [spec(0)];
        drop(open(tmp.path(), None, &specs, "python a.Policy", &machine("A")).unwrap());
        let err = open(tmp.path(), None, &specs, "python b.Other", &machine("A"))
            .err()
            .expect("refused");
        assert!(matches!(err, FolderError::Identity(_)), "{err}");
        assert!(err.to_string().contains("python a.Policy"), "{err}");
        // A refused shard left no results file of its own there.
        let shard = Shard::parse("2/3").unwrap();
        open(
            tmp.path(),
            Some(shard),
            &specs,
            "python b.Other",
            &machine("A"),
        )
        .err()
        .expect("refused");
        assert!(!tmp.path().join(shard.file_name()).exists());
    }
}
