//! The machines a results folder's episodes were driven on.
//!
//! A run's episodes are reproducible bit for bit on one machine, but a
//! network's arithmetic is not the same on every CPU: libtorch (oneDNN)
//! picks its kernels by the instruction set — AVX2, AVX-512, AVX-512-BF16,
//! AMX — and their sums round differently in the last bits, which a closed
//! loop can grow into another ending. A folder resumed over several
//! sessions can so hold episodes of several CPUs, and nothing in the
//! records says so (this project once took one session's AVX-512 machine
//! for an AVX2 one). So each folder lists the machines that drove into it
//! (`machines.txt`, one line each, first seen first), and a run that adds
//! a second machine to a folder says so. The list is rewritten whole
//! (temp file, then rename), so shards starting on two new machines at
//! the same moment can each keep only their own line; a later run on
//! either adds the missing one back.

use std::path::{Path, PathBuf};

pub use ::machine::Machine;

/// The file in a results folder that lists the machines that wrote it.
pub const FILE: &str = "machines.txt";

/// A machines list that cannot be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{0}: {1}")]
pub struct MachinesError(PathBuf, #[source] std::io::Error);

/// Adds `machine` to the list of the results folder `dir` unless it is
/// there, and returns the machines listed before it when it was added
/// (empty when it was listed already or the list is new). A folder that
/// holds `recorded` episodes but no list yet gets a first line saying
/// that their machines are not known, so the list never claims them.
pub fn note(dir: &Path, machine: &Machine, recorded: usize) -> Result<Vec<String>, MachinesError> {
    let path = dir.join(FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(MachinesError(path, e)),
    };
    let line = machine.to_string();
    let mut listed: Vec<String> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(String::from)
        .collect();
    if listed.contains(&line) {
        return Ok(Vec::new());
    }
    if listed.is_empty() && recorded > 0 {
        listed.push(format!(
            "not known: the {recorded} episodes recorded before machines were listed"
        ));
    }
    let before = listed.clone();
    listed.push(line);
    let body = format!("{}\n", listed.join("\n"));
    std::fs::create_dir_all(dir).map_err(|e| MachinesError(dir.to_path_buf(), e))?;
    sim::fsutil::write_atomic(&path, body.as_bytes()).map_err(|e| MachinesError(path, e))?;
    Ok(before)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-core AMD EPYC with the given kernel extensions.
    fn epyc(isa: &[&'static str]) -> Machine {
        Machine {
            cpu: "AMD EPYC".into(),
            family_model: Some(("25".into(), "17".into())),
            cores: 2,
            isa: isa.to_vec(),
        }
    }

    #[test]
    fn a_folder_lists_each_machine_once_and_a_second_one_is_reported() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("nocrash/sam");
        let zen4 = epyc(&["avx2", "fma", "avx512f", "avx512_bf16"]);
        let avx2 = epyc(&["avx2", "fma"]);
        assert!(note(&dir, &zen4, 0).unwrap().is_empty());
        assert!(note(&dir, &zen4, 5).unwrap().is_empty());
        assert_eq!(note(&dir, &avx2, 9).unwrap(), vec![zen4.to_string()]);
        let text = std::fs::read_to_string(dir.join(FILE)).unwrap();
        assert_eq!(text, format!("{zen4}\n{avx2}\n"));
    }

    #[test]
    fn episodes_recorded_before_the_list_are_not_claimed_for_this_machine() {
        let tmp = tempfile::tempdir().unwrap();
        let zen4 = epyc(&["avx2", "fma", "avx512f", "avx512_bf16"]);
        let before = note(tmp.path(), &zen4, 662).unwrap();
        let unknown = "not known: the 662 episodes recorded before machines were listed";
        assert_eq!(before, vec![unknown.to_string()]);
        let text = std::fs::read_to_string(tmp.path().join(FILE)).unwrap();
        assert_eq!(text, format!("{unknown}\n{zen4}\n"));
    }

    #[test]
    fn an_unreadable_list_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(tmp.path().join(FILE)).unwrap();
        let err = note(tmp.path(), &epyc(&[]), 0).unwrap_err();
        assert!(err.to_string().contains(FILE), "{err}");
    }
}
