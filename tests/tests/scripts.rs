//! Every shell script the README tells users to run parses.
//!
//! Bash reads a script one command at a time, so a quoting error deep in
//! a long script surfaces only when a run reaches it: `scripts/reproduce`
//! collected data and trained for hours, and then its `ship` stage, whose
//! `"${PRECISION:-the agent's default}"` holds an unclosed quote, could not
//! be parsed. `bash -n` parses the whole file without running anything.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Whether `path` is a shell script: a `.sh` file, or one whose first line
/// names bash or sh.
fn is_shell(path: &Path) -> bool {
    if path.extension().is_some_and(|e| e == "sh") {
        return true;
    }
    let Ok(text) = std::fs::read(path) else {
        return false;
    };
    let first = text.split(|&b| b == b'\n').next().unwrap_or(&[]);
    let first = String::from_utf8_lossy(first);
    first.starts_with("#!") && (first.contains("bash") || first.ends_with("/sh"))
}

/// Whether bash parses `path` without running it; else its message.
fn parses(path: &Path) -> Result<(), String> {
    let out = Command::new("bash").arg("-n").arg(path).output().unwrap();
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

#[test]
fn every_shell_script_parses() {
    let root = samdrive_tests::workspace_root();
    let found: Vec<PathBuf> = ["scripts", ".ci", "examples"]
        .iter()
        .flat_map(|dir| samdrive_tests::files_under(&root.join(dir), &is_shell))
        .collect();
    let names: Vec<String> = found
        .iter()
        .filter_map(|p| Some(p.file_name()?.to_str()?.to_string()))
        .collect();
    // The scripts the README names are all found, so a moved folder does
    // not pass this test by finding nothing.
    for want in ["reproduce", "compare", "ablate", "setup", "run", "kill"] {
        assert!(
            names.iter().any(|n| n == want),
            "{want} not found: {names:?}"
        );
    }
    let failed: Vec<String> = found
        .iter()
        .filter_map(|p| parses(p).err().map(|e| format!("{}: {e}", p.display())))
        .collect();
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}

/// The check itself catches the defect it was written for.
#[test]
fn an_unclosed_quote_inside_an_expansion_is_caught() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.sh");
    std::fs::write(
        &bad,
        "if true; then\n  echo \"${X:-the agent's default}\"\nfi\n",
    )
    .unwrap();
    assert!(parses(&bad).is_err());
    let good = dir.path().join("good.sh");
    std::fs::write(
        &good,
        "x=${X:-\"the agent's default\"}\nif true; then\n  echo \"$x\"\nfi\n",
    )
    .unwrap();
    assert_eq!(parses(&good), Ok(()));
}
