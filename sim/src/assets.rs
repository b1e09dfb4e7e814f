//! Where the workspace's data lives (`towns/`, `suites/`), so commands work
//! from any directory: `$SAMDRIVE_DATA` if set, else the workspace this
//! crate was built in, else the current directory.

use std::path::{Path, PathBuf};

/// The folder holding `towns/` and `suites/`.
pub fn data_root() -> PathBuf {
    if let Some(dir) = std::env::var_os("SAMDRIVE_DATA") {
        return PathBuf::from(dir);
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    if built.join("towns").is_dir() {
        return built;
    }
    PathBuf::from(".")
}

/// Path of a town given by name (`Town01` → `towns/Town01.ron`) or by path.
pub fn town_path(town: &str) -> PathBuf {
    if town.ends_with(".ron") || town.contains('/') {
        PathBuf::from(town)
    } else {
        data_root().join("towns").join(format!("{town}.ron"))
    }
}

/// Path of a suite given by name (`nocrash` → `suites/nocrash.ron`) or by path.
pub fn suite_path(suite: &str) -> PathBuf {
    if suite.ends_with(".ron") || suite.contains('/') {
        PathBuf::from(suite)
    } else {
        data_root()
            .join("suites")
            .join(format!("{}.ron", suite.to_lowercase()))
    }
}
