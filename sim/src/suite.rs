//! Benchmark suites (`suites/*.ron`) as data, in one schema: for each
//! town, named lists of (start, goal) spawn-point pairs, and a `benchmark`
//! section with the conditions (town + weathers), the tasks (pose list +
//! traffic), the timeout rule and whether collisions end an episode. A user
//! adds a suite by adding a file. [`Suite`] reads and checks all of it (the
//! benchmarks, the Python environment); [`PoseLists`] only the poses
//! (`sim routes`), ignoring the rest; both share one error type, so a
//! broken suite file reads the same wherever it is opened.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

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

/// A town and the weathers it is driven under.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// Column name ("Training", "New town", …).
    pub name: String,
    /// Town.
    pub town: String,
    /// CARLA weather ids.
    pub weathers: Vec<u8>,
}

/// A pose list driven with some traffic.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Column name ("Empty", "Regular", "Dense", …).
    pub name: String,
    /// Which pose list of the town.
    pub poses: String,
    /// Town → (vehicles, pedestrians).
    pub traffic: BTreeMap<String, (usize, usize)>,
}

/// `timeout = seconds_per_km × route km + plus_s`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timeout {
    /// Seconds per km of route (720 = 5 km/h).
    pub seconds_per_km: f64,
    /// Constant, seconds.
    pub plus_s: f64,
}

impl Timeout {
    /// The timeout of a route of `route_m` metres, seconds.
    pub fn seconds(&self, route_m: f64) -> f64 {
        route_m / 1000.0 * self.seconds_per_km + self.plus_s
    }
}

/// How episodes are run and judged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Benchmark {
    /// Town/weather conditions.
    pub conditions: Vec<Condition>,
    /// Traffic tasks.
    pub tasks: Vec<Task>,
    /// Time limit rule.
    pub timeout: Timeout,
    /// NoCrash: a collision of any class fails the episode at once.
    pub collisions_end_episode: bool,
    /// Straight-line distance to the goal that counts as arrival, m.
    pub success_distance_m: f64,
}

/// A suite file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    /// Name.
    pub name: String,
    /// Town → pose list name → (start, goal) spawn points (what
    /// [`PoseLists`] reads alone).
    pub poses: Poses,
    /// The benchmark's definition.
    pub benchmark: Benchmark,
}

impl Suite {
    /// Reads and checks a suite file.
    pub fn load(path: &Path) -> Result<Self, SuiteError> {
        Self::parse(&read(path)?, path)
    }

    /// Parses suite text (`path` names it in errors).
    pub fn parse(src: &str, path: &Path) -> Result<Self, SuiteError> {
        let s: Suite = parse(src, path)?;
        let bad = |what: String| Err(SuiteError::Invalid(path.to_path_buf(), what));
        let b = &s.benchmark;
        if b.conditions.is_empty() || b.tasks.is_empty() {
            return bad("benchmark: needs at least one condition and one task".into());
        }
        for c in &b.conditions {
            if c.weathers.is_empty() || c.weathers.iter().any(|w| !(1..=14).contains(w)) {
                return bad(format!(
                    "condition '{}': weathers must be CARLA ids 1..14",
                    c.name
                ));
            }
            let Some(lists) = s.poses.get(&c.town) else {
                return bad(format!(
                    "condition '{}': no poses for town '{}'",
                    c.name, c.town
                ));
            };
            for t in &b.tasks {
                if !lists.contains_key(&t.poses) {
                    return bad(format!(
                        "task '{}': town '{}' has no pose list '{}'",
                        t.name, c.town, t.poses
                    ));
                }
                if !t.traffic.contains_key(&c.town) {
                    return bad(format!(
                        "task '{}': no traffic given for town '{}'",
                        t.name, c.town
                    ));
                }
            }
        }
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(b.success_distance_m) || !positive(b.timeout.seconds_per_km) {
            return bad(
                "benchmark: success_distance_m and timeout.seconds_per_km must be positive".into(),
            );
        }
        Ok(s)
    }

    /// The suite named `name` in the workspace's `suites/`.
    pub fn named(name: &str) -> Result<Self, SuiteError> {
        Self::load(&crate::assets::suite_path(name))
    }

    /// The (start, goal) pairs of `task` in `town`.
    pub fn poses_of(&self, town: &str, task: &Task) -> &[(usize, usize)] {
        &self.poses[town][&task.poses]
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
