//! Benchmark pose lists (`suites/*.ron`): for each town, named lists of
//! (start, goal) spawn-point pairs. The benchmark crate reads the same files
//! for the rest of a suite's definition; here only the poses matter, so
//! other fields are ignored.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

/// The pose lists of a suite.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PoseLists {
    /// Suite name.
    pub name: String,
    /// Town → task name → (start, goal) pairs.
    pub poses: BTreeMap<String, BTreeMap<String, Vec<(usize, usize)>>>,
}

/// Why a suite file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    /// I/O failure.
    #[error("{0}: cannot read: {1}")]
    Io(std::path::PathBuf, #[source] std::io::Error),
    /// RON syntax or schema error.
    #[error("{0}:{1}: {2}")]
    Parse(std::path::PathBuf, usize, String),
}

impl PoseLists {
    /// Reads a suite file.
    pub fn load(path: &Path) -> Result<Self, SuiteError> {
        let src =
            std::fs::read_to_string(path).map_err(|e| SuiteError::Io(path.to_path_buf(), e))?;
        ron::from_str(&src).map_err(|e| {
            SuiteError::Parse(path.to_path_buf(), e.span.start.line, e.code.to_string())
        })
    }
}
