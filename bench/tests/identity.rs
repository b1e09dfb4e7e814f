//! A results folder names the driver that wrote it (`driver.txt`), and a
//! run of another driver under the same name is refused before it drives:
//! a replaced shipped network or a run trained on must not resume into
//! the old one's records.

use std::process::Command;

use bench::driver_spec::DriverSpec;

/// `bench nocrash --driver expert` on one episode, filed under `results`.
fn bench_expert(results: &std::path::Path) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args([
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
        ])
        .arg("--results")
        .arg(results)
        .env("LP_NUM_THREADS", "1")
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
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
    let (ok, err) = bench_expert(tmp.path());
    assert!(!ok, "the run went ahead");
    assert!(
        err.contains("mimic stale.ckpt") && err.contains("--results"),
        "{err}"
    );
    let records = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap_or_default();
    assert!(records.is_empty(), "it drove: {records}");
}

#[test]
fn a_new_results_folder_records_its_driver() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, err) = bench_expert(tmp.path());
    assert!(ok, "{err}");
    let id = std::fs::read_to_string(tmp.path().join("nocrash/expert/driver.txt")).unwrap();
    assert_eq!(id, "expert\n");
    // The same driver again resumes (nothing left to run).
    let (ok, err) = bench_expert(tmp.path());
    assert!(ok, "{err}");
}

#[test]
fn a_network_is_identified_by_its_weights_and_settings_not_its_path() {
    let shipped = agent::ship::shipped_dir("squeeze-cpu");
    let tmp = tempfile::tempdir().unwrap();
    let copy = |to: &std::path::Path| {
        std::fs::create_dir_all(to).unwrap();
        for f in ["config.ron", "stale.ckpt"] {
            std::fs::copy(shipped.join(f), to.join(f)).unwrap();
        }
    };
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    copy(&a);
    copy(&b);
    let id = |dir: &std::path::Path| {
        format!("squeeze:{}", dir.display())
            .parse::<DriverSpec>()
            .unwrap()
            .identity()
            .unwrap()
    };
    assert_eq!(id(&a), id(&b), "the same weights in another folder");
    assert!(id(&a).starts_with("squeeze stale.ckpt "), "{}", id(&a));
    // One byte of the weights changed.
    let ckpt = b.join("stale.ckpt");
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 1;
    std::fs::write(&ckpt, &bytes).unwrap();
    assert_ne!(id(&a), id(&b));
    // The settings changed, the weights not.
    copy(&b);
    let cfg = b.join("config.ron");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, format!("{text}\n")).unwrap();
    assert_ne!(id(&a), id(&b));
}
