//! A benchmark suite as data: `suites/<name>.ron` holds the pose lists
//! (the schema's shared part, `sim::suite`, which `sim routes` also reads)
//! and a `benchmark` section with the
//! conditions (town + weathers), the tasks (pose list + traffic), the
//! timeout rule and whether collisions end an episode. A user adds a suite
//! by adding a file.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
pub use sim::suite::SuiteError;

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
    /// Town → pose list name → (start, goal) spawn points (`sim::suite`'s
    /// schema, which this one extends).
    pub poses: sim::suite::Poses,
    /// The benchmark's definition.
    pub benchmark: Benchmark,
}

impl Suite {
    /// Reads and checks a suite file.
    pub fn load(path: &Path) -> Result<Self, SuiteError> {
        Self::parse(&sim::suite::read(path)?, path)
    }

    /// Parses suite text (`path` names it in errors).
    pub fn parse(src: &str, path: &Path) -> Result<Self, SuiteError> {
        let s: Suite = sim::suite::parse(src, path)?;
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
        Self::load(&sim::assets::suite_path(name))
    }

    /// The (start, goal) pairs of `task` in `town`.
    pub fn poses_of(&self, town: &str, task: &Task) -> &[(usize, usize)] {
        &self.poses[town][&task.poses]
    }
}
