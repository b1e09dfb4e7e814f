//! Benchmark suites (`suites/*.ron`): the schema's shared part and its
//! reader. A suite file holds, for each town, named lists of (start, goal)
//! spawn-point pairs, and a `benchmark` section that only the benchmark
//! crate reads (`bench::suite::Suite` extends this schema with it). Here
//! only the poses matter (`sim routes` plans them), so other fields are
//! ignored; both readers share one error type, so a broken suite file
//! reads the same wherever it is opened.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde::de::DeserializeOwned;

/// Town → pose list name → (start, goal) spawn points: the part of a suite
/// every reader shares.
pub type Poses = BTreeMap<String, BTreeMap<String, Vec<(usize, usize)>>>;

/// The pose lists of a suite.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PoseLists {
    /// Suite name.
    pub name: String,
    /// Town → task name → (start, goal) pairs.
    pub poses: Poses,
}

/// Why a suite file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    /// Unreadable.
    #[error("{0}: cannot read: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// RON syntax or schema error: file, line, column, what.
    #[error("{0}:{1}:{2}: {3}")]
    Parse(PathBuf, usize, usize, String),
    /// Inconsistent content.
    #[error("{0}: {1}")]
    Invalid(PathBuf, String),
}

/// The text of the suite file `path`.
pub fn read(path: &Path) -> Result<String, SuiteError> {
    std::fs::read_to_string(path).map_err(|e| SuiteError::Io(path.to_path_buf(), e))
}

/// Suite text `src` read as `T` (`path` names it in errors, with the line
/// and column RON stopped at).
pub fn parse<T: DeserializeOwned>(src: &str, path: &Path) -> Result<T, SuiteError> {
    ron::from_str(src).map_err(|e| {
        SuiteError::Parse(
            path.to_path_buf(),
            e.span.start.line,
            e.span.start.col,
            e.code.to_string(),
        )
    })
}

impl PoseLists {
    /// Reads a suite file.
    pub fn load(path: &Path) -> Result<Self, SuiteError> {
        parse(&read(path)?, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parse_error_names_file_line_and_column() {
        let src = "(name: \"x\", poses: {\"Town01\": {\"a\": [(1, 2), (3)]}})";
        let e = parse::<PoseLists>(src, Path::new("s.ron")).unwrap_err();
        let SuiteError::Parse(p, line, col, _) = &e else {
            panic!("{e}")
        };
        assert_eq!((p.as_path(), *line), (Path::new("s.ron"), 1));
        assert!(*col > 40, "{e}");
        assert!(e.to_string().starts_with("s.ron:1:"), "{e}");
    }

    #[test]
    fn the_benchmark_section_is_ignored_here() {
        let src = "(name: \"x\", poses: {\"T\": {\"a\": [(1, 2)]}}, benchmark: (anything: 3))";
        let p: PoseLists = parse(src, Path::new("s.ron")).unwrap();
        assert_eq!(p.poses["T"]["a"], vec![(1, 2)]);
    }
}
