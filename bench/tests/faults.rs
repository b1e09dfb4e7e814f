//! Faults a long benchmark meets: a second run writing the same results
//! file, a disk that fills up mid-run, and a results folder that another
//! driver of the same name wrote (`driver.txt`).

use std::process::Command;

use bench::record::{self, Results};

const ARGS: &[&str] = &[
    "nocrash",
    "--driver",
    "expert",
    "--conditions",
    "Training",
    "--traffic",
    "Empty",
    "--routes",
    "0..1",
    "--reps",
    "1",
    "--videos",
    "none",
    "--workers",
    "1",
];

/// `bench ARGS --results dir`, through `sh` with a file-size limit of
/// `kb` KiB (none when `None`) and SIGXFSZ ignored, so a write past the
/// limit fails as on a full disk instead of killing the process.
fn bench(dir: &std::path::Path, kb: Option<u64>) -> (bool, String) {
    let limit = kb.map_or(String::new(), |k| format!("ulimit -f {k}; "));
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!("trap '' XFSZ; {limit}exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_bench"))
        .args(ARGS)
        .arg("--results")
        .arg(dir)
        .env("LP_NUM_THREADS", "1")
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn sorted_records(dir: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("nocrash/expert/episodes.jsonl")).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines.sort();
    lines
}

#[test]
fn a_second_writer_of_one_results_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episodes.jsonl");
    let first = Results::open(&path).unwrap();
    let e = Results::open(&path).unwrap_err().to_string();
    assert!(
        e.contains("is in use by another run") && e.contains("bench, process"),
        "{e}"
    );
    drop(first);
    Results::open(&path).unwrap();
}

#[test]
fn a_benchmark_that_cannot_write_stops_naming_the_file_and_resumes_to_the_same_records() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let full = tmp.path().join("full");
    let (ok, err) = bench(&whole, None);
    assert!(ok, "{err}");
    assert_eq!(sorted_records(&whole).len(), 4);
    // 1 KiB: room for one record, not for four.
    let (ok, err) = bench(&full, Some(1));
    assert!(!ok, "it must fail");
    assert!(
        err.contains("episodes.jsonl") && err.contains("File too large"),
        "{err}"
    );
    // What is on disk reads as whole records only.
    let kept = record::read(&full.join("nocrash/expert/episodes.jsonl")).unwrap();
    assert!(kept.len() < 4);
    let (ok, err) = bench(&full, None);
    assert!(ok, "{err}");
    assert_eq!(sorted_records(&whole), sorted_records(&full));
}

#[test]
fn a_results_folder_written_by_another_driver_is_refused_before_any_episode() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("nocrash/expert");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("driver.txt"),
        "mimic stale.ckpt 1 crc 0 config crc 0\n",
    )
    .unwrap();
    let (ok, err) = bench(tmp.path(), None);
    assert!(!ok, "the run went ahead");
    assert!(
        err.contains("mimic stale.ckpt") && err.contains("--results"),
        "{err}"
    );
    let records = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap_or_default();
    assert!(records.is_empty(), "it drove: {records}");
}

#[test]
fn a_new_results_folder_records_its_driver_and_resumes_with_it() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, err) = bench(tmp.path(), None);
    assert!(ok, "{err}");
    let id = std::fs::read_to_string(tmp.path().join("nocrash/expert/driver.txt")).unwrap();
    assert_eq!(id, "expert\n");
    let (ok, err) = bench(tmp.path(), None);
    assert!(ok, "{err}");
}

#[test]
fn a_run_lists_its_machine_in_the_results_folder_once() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, err) = bench(tmp.path(), None);
    assert!(ok, "{err}");
    let this = bench::machine::Machine::this().to_string();
    assert!(
        err.contains(&this),
        "the log does not name the machine: {err}"
    );
    let list = tmp.path().join("nocrash/expert/machines.txt");
    assert_eq!(std::fs::read_to_string(&list).unwrap(), format!("{this}\n"));
    // A second run on the same machine (nothing left to drive) adds nothing.
    let (ok, err) = bench(tmp.path(), None);
    assert!(ok, "{err}");
    assert_eq!(std::fs::read_to_string(&list).unwrap(), format!("{this}\n"));
}
