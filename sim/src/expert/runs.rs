//! The records of `sim expert`: one run's (or one shard's) route outcomes
//! with the settings that made them, written as RON so that shards run on
//! many machines merge into exactly the report of one unsharded run, and
//! the report itself.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::eval::RouteOutcome;
use crate::shard::Shard;

/// What an expert run drove, and how each route went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExpertRun {
    /// The town's name.
    pub town: String,
    /// NPC vehicles.
    pub vehicles: usize,
    /// Pedestrians.
    pub pedestrians: usize,
    /// Routes in the whole run (all shards).
    pub routes: usize,
    /// Seed of route 0 (route k uses seed + k).
    pub seed: u64,
    /// Which shards these outcomes are: `(index, count)` of each; empty
    /// for an unsharded run.
    pub shards: Vec<(usize, usize)>,
    /// The outcomes, by route number.
    pub outcomes: Vec<RouteOutcome>,
}

/// Why records could not be read or merged.
#[derive(Debug, thiserror::Error)]
pub enum RunsError {
    /// A file could not be read or parsed.
    #[error("{path}: {msg}")]
    File {
        /// The file.
        path: String,
        /// What was wrong (with the line and column for a parse error).
        msg: String,
    },
    /// The files do not belong to one run.
    #[error("cannot merge: {0}")]
    Mismatch(String),
}

impl ExpertRun {
    /// The route numbers `shard` drives of `routes` (all of them unsharded).
    pub fn indices(routes: usize, shard: Option<Shard>) -> Vec<usize> {
        (0..routes)
            .filter(|&k| shard.is_none_or(|s| s.owns(k as u64)))
            .collect()
    }

    /// The file name of a run's records: `expert.ron`, or
    /// `expert.shard-I-of-N.ron` for a shard.
    pub fn file_name(shard: Option<Shard>) -> String {
        match shard {
            Some(s) => format!("expert.{}.ron", s.tag()),
            None => "expert.ron".into(),
        }
    }

    /// Reads records written by [`ExpertRun::to_ron`].
    pub fn read(path: &Path) -> Result<Self, RunsError> {
        let file = |msg: String| RunsError::File {
            path: path.display().to_string(),
            msg,
        };
        let text = std::fs::read_to_string(path).map_err(|e| file(e.to_string()))?;
        let run: Self = ron::from_str(&text).map_err(|e| file(e.to_string()))?;
        run.check().map_err(file)?;
        Ok(run)
    }

    /// The records as RON.
    pub fn to_ron(&self) -> String {
        let pretty = ron::ser::PrettyConfig::default().depth_limit(2);
        ron::ser::to_string_pretty(self, pretty).expect("plain data serialises")
    }

    /// Every outcome's route number is in range, owned by one of the
    /// shards, and given once.
    fn check(&self) -> Result<(), String> {
        let owned = |k: usize| {
            self.shards.is_empty()
                || self
                    .shards
                    .iter()
                    .any(|&(i, n)| n > 0 && i < n && k % n == i)
        };
        let mut seen = std::collections::BTreeSet::new();
        for o in &self.outcomes {
            if o.index >= self.routes || !owned(o.index) {
                return Err(format!(
                    "route {} is not one of this file's routes ({} routes, shards {:?})",
                    o.index, self.routes, self.shards
                ));
            }
            if !seen.insert(o.index) {
                return Err(format!("route {} is given twice", o.index));
            }
        }
        Ok(())
    }

    /// The union of shards of one run: the same town, traffic, routes and
    /// seed; each shard once; outcomes by route number. Merging every
    /// shard of a run gives exactly the unsharded run's records.
    pub fn merge(parts: Vec<Self>) -> Result<Self, RunsError> {
        let mut parts = parts.into_iter();
        let mut all = parts
            .next()
            .ok_or_else(|| RunsError::Mismatch("no records given".into()))?;
        for p in parts {
            let key = |r: &Self| (r.town.clone(), r.vehicles, r.pedestrians, r.routes, r.seed);
            if key(&p) != key(&all) {
                return Err(RunsError::Mismatch(format!(
                    "{} with {} vehicles, {} pedestrians, {} routes from seed {} is not the run of {} with {} vehicles, {} pedestrians, {} routes from seed {}",
                    p.town,
                    p.vehicles,
                    p.pedestrians,
                    p.routes,
                    p.seed,
                    all.town,
                    all.vehicles,
                    all.pedestrians,
                    all.routes,
                    all.seed
                )));
            }
            if p.shards.is_empty() || all.shards.is_empty() {
                return Err(RunsError::Mismatch(
                    "an unsharded run already holds every route".into(),
                ));
            }
            if let Some(s) = p.shards.iter().find(|s| all.shards.contains(s)) {
                return Err(RunsError::Mismatch(format!(
                    "shard {} of {} is given twice",
                    s.0, s.1
                )));
            }
            all.shards.extend(p.shards);
            all.outcomes.extend(p.outcomes);
        }
        all.shards.sort_unstable();
        all.outcomes.sort_by_key(|o| o.index);
        all.check().map_err(RunsError::Mismatch)?;
        if all.outcomes.len() == all.routes {
            // Complete: the records of the unsharded run.
            all.shards.clear();
        }
        Ok(all)
    }

    /// The report `sim expert` prints: clean arrivals, distance and time,
    /// and the routes of each failure mode; a first line names what is
    /// missing when shards are.
    pub fn report(&self) -> String {
        let out = &self.outcomes;
        let mut text = String::new();
        if out.len() < self.routes {
            let shards: Vec<String> = self
                .shards
                .iter()
                .map(|(i, n)| format!("{i}/{n}"))
                .collect();
            let _ = writeln!(
                text,
                "shards {}: {} of the run's {} routes",
                shards.join(", "),
                out.len(),
                self.routes
            );
        }
        let ok = out.iter().filter(|o| o.success()).count();
        let km: f64 = out.iter().map(|o| o.length).sum::<f64>() / 1000.0;
        let hours: f64 = out.iter().map(|o| o.seconds).sum::<f64>() / 3600.0;
        let _ = writeln!(
            text,
            "{} with {} vehicles and {} pedestrians: {ok}/{} routes clean to the goal ({:.1} %), {km:.1} km in {:.2} simulated hours",
            self.town,
            self.vehicles,
            self.pedestrians,
            out.len(),
            100.0 * ok as f64 / out.len().max(1) as f64,
            hours
        );
        let mut modes: std::collections::BTreeMap<&str, Vec<usize>> = Default::default();
        for o in out {
            if let Some(f) = o.failure() {
                modes.entry(f).or_default().push(o.index);
            }
        }
        for (mode, idx) in modes {
            let list: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
            let _ = writeln!(text, "  {mode}: {} (routes {})", idx.len(), list.join(", "));
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::Infractions;

    fn outcome(index: usize, reached: bool) -> RouteOutcome {
        RouteOutcome {
            index,
            start: index,
            goal: index + 1,
            length: 150.0,
            reached,
            seconds: 30.0,
            infractions: Infractions::default(),
        }
    }

    fn run(shard: Option<Shard>) -> ExpertRun {
        ExpertRun {
            town: "Town01".into(),
            vehicles: 10,
            pedestrians: 5,
            routes: 7,
            seed: 1,
            shards: shard.map(|s| (s.index, s.count)).into_iter().collect(),
            outcomes: ExpertRun::indices(7, shard)
                .into_iter()
                .map(|k| outcome(k, k != 4))
                .collect(),
        }
    }

    #[test]
    fn three_shards_merge_into_the_unsharded_records_and_report() {
        let shards: Vec<ExpertRun> = [2, 0, 1]
            .into_iter()
            .map(|i| run(Some(Shard::new(i, 3).unwrap())))
            .collect();
        let merged = ExpertRun::merge(shards).unwrap();
        assert_eq!(merged, run(None));
        assert_eq!(merged.report(), run(None).report());
        assert!(merged.report().contains("timeout: 1 (routes 4)"));
    }

    #[test]
    fn records_round_trip_through_ron() {
        let r = run(Some(Shard::new(1, 2).unwrap()));
        let dir = tempfile::tempdir().unwrap();
        let path = dir
            .path()
            .join(ExpertRun::file_name(Some(Shard::new(1, 2).unwrap())));
        std::fs::write(&path, r.to_ron()).unwrap();
        assert_eq!(ExpertRun::read(&path).unwrap(), r);
        assert!(path.ends_with("expert.shard-1-of-2.ron"));
    }

    #[test]
    fn a_missing_shard_is_named_in_the_report() {
        let parts = vec![
            run(Some(Shard::new(0, 3).unwrap())),
            run(Some(Shard::new(2, 3).unwrap())),
        ];
        let merged = ExpertRun::merge(parts).unwrap();
        assert!(
            merged
                .report()
                .starts_with("shards 0/3, 2/3: 5 of the run's 7 routes\n"),
            "{}",
            merged.report()
        );
    }

    #[test]
    fn records_of_another_run_or_a_shard_twice_are_refused() {
        let s0 = || run(Some(Shard::new(0, 2).unwrap()));
        let mut other = run(Some(Shard::new(1, 2).unwrap()));
        other.seed = 9;
        let e = ExpertRun::merge(vec![s0(), other]).unwrap_err().to_string();
        assert!(e.contains("from seed 9 is not the run"), "{e}");
        let e = ExpertRun::merge(vec![s0(), s0()]).unwrap_err().to_string();
        assert!(e.contains("shard 0 of 2 is given twice"), "{e}");
        let e = ExpertRun::merge(vec![run(None), s0()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unsharded"), "{e}");
    }

    #[test]
    fn a_damaged_file_is_named_with_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("expert.ron");
        let text = run(None).to_ron().replace("routes: 7", "routes: seven");
        std::fs::write(&path, text).unwrap();
        let e = ExpertRun::read(&path).unwrap_err().to_string();
        assert!(e.starts_with(&path.display().to_string()), "{e}");
        assert!(e.contains(':'), "{e}");
        let mut bad = run(None);
        bad.outcomes[1].index = 0;
        std::fs::write(&path, bad.to_ron()).unwrap();
        let e = ExpertRun::read(&path).unwrap_err().to_string();
        assert!(e.contains("route 0 is given twice"), "{e}");
    }
}
