//! `agent train`'s ablation flags: a bad value is refused before any data
//! is read, naming the flag and what is wrong.

use std::process::Command;

fn train(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_agent"))
        .args(["--device", "cpu", "train"])
        .args(args)
        .args(["--data", "/nowhere/data", "--out", "/nowhere/run"])
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_ablation_flags_are_named() {
    let (ok, err) = train(&["squeeze", "--intentions", "lights"]);
    assert!(
        !ok && err.contains("'lights'") && err.contains("pedestrian"),
        "{err}"
    );
    let (ok, err) = train(&["mimic", "--mimic-weights", "q=0.01"]);
    assert!(
        !ok && err.contains("--mimic-weights") && err.contains("p, m and i"),
        "{err}"
    );
    let (ok, err) = train(&["squeeze", "--mimic-hours", "5"]);
    assert!(
        !ok && err.contains("--mimic-hours") && err.contains("mimic network"),
        "{err}"
    );
    let (ok, err) = train(&["sam-nm", "--intentions", "light"]);
    assert!(!ok && err.contains("--intentions"), "{err}");
    let (ok, err) = train(&["mimic", "--mimic-terms", "p,x"]);
    assert!(!ok && err.contains("'x'"), "{err}");
    // Good flags get as far as the data, which is then named.
    let (ok, err) = train(&["mimic", "--mimic-terms", "p,m", "--mimic-hours", "5"]);
    assert!(!ok && err.contains("/nowhere/data"), "{err}");
}
