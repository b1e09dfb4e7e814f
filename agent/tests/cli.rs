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

/// The commands `scripts/compare` and `scripts/ablate` would run.
fn script_commands(script: &str) -> Vec<String> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scripts")
        .join(script);
    let out = Command::new("bash")
        .arg(&path)
        .env("DRY", "1")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn every_training_command_of_the_scripts_parses() {
    let mut checked = 0;
    for script in ["compare", "ablate"] {
        for line in script_commands(script) {
            let Some(rest) = line.strip_prefix("target/release/agent ") else {
                continue;
            };
            // Pointed at data that does not exist, a command whose flags
            // and settings are valid fails only there, naming it.
            let args: Vec<String> = rest
                .split_whitespace()
                .map(|a| match a {
                    "data/train" | "data/train-s13" => "/nowhere/data".into(),
                    "data/val" | "data/val-s13" => "/nowhere/val".into(),
                    other => other.into(),
                })
                .collect();
            let out = Command::new(env!("CARGO_BIN_EXE_agent"))
                .args(&args)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                !out.status.success() && err.contains("/nowhere/data"),
                "{script}: {line}\n{err}"
            );
            checked += 1;
        }
    }
    // compare: 8 networks, each in two steps, less the first steps
    // committed under models/ that the script goes on from; ablate: 3
    // intention subsets and their control, once for the default seed, +
    // 3 + 3 + 4 + 2 mimic (Table 5's two and their control), the mimic
    // networks in two steps.
    assert_eq!(checked, 8 * 2 - committed_first_steps() + 4 + 12 * 2);
}

/// The first steps `scripts/compare` skips: committed as
/// `models/NAME-cpu-step1` where `runs/NAME-cpu` is absent (its
/// `committed`, which guards every network's first step), which a fresh
/// clone and a working checkout differ in.
fn committed_first_steps() -> usize {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let Ok(models) = std::fs::read_dir(root.join("models")) else {
        return 0;
    };
    models
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter_map(|f| f.strip_suffix("-cpu-step1").map(str::to_string))
        .filter(|n| root.join(format!("models/{n}-cpu-step1")).is_dir())
        .filter(|n| !root.join(format!("runs/{n}-cpu")).is_dir())
        .count()
}
