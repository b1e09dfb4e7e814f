//! The error every data file (towns, weathers, suites) reports: what is
//! wrong, in which file, at which line, in which field. These files are
//! edited by hand, so the message has to lead straight to the mistake.

use std::fmt;
use std::path::PathBuf;

/// A data file that cannot be used, and where it went wrong.
#[derive(Debug, thiserror::Error)]
pub struct DataError {
    /// The file that was read (or a name for in-memory text).
    pub file: PathBuf,
    /// 1-based line of the offending item, where it can be found.
    pub line: Option<usize>,
    /// Path of the offending field, e.g. `lanes[12].successors`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl DataError {
    /// An error reading `file` at all.
    pub fn unreadable(file: impl Into<PathBuf>, e: &std::io::Error) -> Self {
        Self {
            file: file.into(),
            line: None,
            field: String::new(),
            message: format!("cannot read: {e}"),
        }
    }

    /// A RON syntax or schema error.
    pub fn ron(file: impl Into<PathBuf>, e: &ron::error::SpannedError) -> Self {
        Self {
            file: file.into(),
            line: Some(e.span.start.line),
            field: String::new(),
            message: e.code.to_string(),
        }
    }
}

/// The 1-based line of a hand-written RON file where `field:` is set
/// (its first occurrence), so a range error can point at it.
pub fn line_of(src: &str, field: &str) -> Option<usize> {
    let key = format!("{field}:");
    src.lines()
        .position(|l| l.trim_start().starts_with(&key))
        .map(|i| i + 1)
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": {}: {}", self.field, self.message)
        }
    }
}
