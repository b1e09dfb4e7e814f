//! Cross-crate integration tests: what a user does with the three crates
//! together (`tests/pipeline.rs`: collect, train, benchmark), and what holds
//! across them (`tests/suite_routes.rs`, `tests/module_cycles.rs`).

use std::path::{Path, PathBuf};

/// The workspace root (this crate lives in `tests/`), for the tests that
/// read the project's own files.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The files under `dir`, recursively, that `keep` accepts. Panics naming
/// a folder that cannot be read, so that a moved folder fails the test
/// that walks it instead of passing it with nothing found.
pub fn files_under(dir: &Path, keep: &dyn Fn(&Path) -> bool) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .path();
        if path.is_dir() {
            out.extend(files_under(&path, keep));
        } else if keep(&path) {
            out.push(path);
        }
    }
    out
}
