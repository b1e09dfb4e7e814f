//! A driver's identity, which a results folder records (`driver.txt`) so
//! that a replaced shipped network or a run trained on never resumes into
//! the old one's records (the refusal itself: `faults.rs`).

use bench::driver_spec::DriverSpec;
use std::path::Path;

/// The shipped squeeze network's settings and weights copied to `to`: a
/// run of its own.
fn copy_shipped(to: &Path) {
    let shipped = agent::ship::shipped_dir("squeeze-cpu");
    std::fs::create_dir_all(to).unwrap();
    for f in ["config.ron", "stale.ckpt"] {
        std::fs::copy(shipped.join(f), to.join(f)).unwrap();
    }
}

/// The identity `squeeze:DIR` records.
fn identity_of(dir: &Path) -> String {
    format!("squeeze:{}", dir.display())
        .parse::<DriverSpec>()
        .unwrap()
        .identity()
        .unwrap()
}

/// One byte of `file` flipped: a retrained network, as far as its
/// checksum can tell.
fn flip_a_byte(file: &Path) {
    let mut bytes = std::fs::read(file).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 1;
    std::fs::write(file, &bytes).unwrap();
}

#[test]
fn a_network_is_identified_by_its_weights_and_settings_not_its_path() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    copy_shipped(&a);
    copy_shipped(&b);
    let id = identity_of;
    assert_eq!(id(&a), id(&b), "the same weights in another folder");
    assert!(id(&a).starts_with("squeeze stale.ckpt "), "{}", id(&a));
    flip_a_byte(&b.join("stale.ckpt"));
    assert_ne!(id(&a), id(&b));
    // The settings changed, the weights not.
    copy_shipped(&b);
    let cfg = b.join("config.ron");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, format!("{text}\n")).unwrap();
    assert_ne!(id(&a), id(&b));
}

#[test]
fn a_squeeze_run_on_a_perception_runs_estimates_is_identified_by_both() {
    let tmp = tempfile::tempdir().unwrap();
    // The perception run's identity only reads its files, so any run's
    // files stand in for one.
    let (perception, run) = (tmp.path().join("perception"), tmp.path().join("run"));
    copy_shipped(&perception);
    copy_shipped(&run);
    let cfg = run.join("config.ron");
    let text = std::fs::read_to_string(&cfg).unwrap();
    let named = text.replacen(
        "net: Squeeze,",
        &format!(
            "net: Squeeze,\n    perception: Some({:?}),",
            perception.display().to_string()
        ),
        1,
    );
    assert_ne!(named, text, "the shipped config names its network");
    std::fs::write(&cfg, named).unwrap();
    let before = identity_of(&run);
    assert!(before.contains(" perception stale.ckpt "), "{before}");
    // The perception network retrained: this run's files are unchanged,
    // the driver is not.
    flip_a_byte(&perception.join("stale.ckpt"));
    assert_ne!(before, identity_of(&run));
}
