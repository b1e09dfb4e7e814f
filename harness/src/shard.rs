//! One shard of a benchmark, for runs spread over many machines or jobs:
//! shard `I` of `N` runs the planned episodes whose position in the plan
//! is `I` modulo `N` (the plan's order is fixed by the suite and the
//! flags, so every shard sees the same plan) and files them in
//! `episodes.shard-I-of-N.jsonl` beside `episodes.jsonl`. Episodes are
//! reproducible on their own (their seed depends on their key only), so
//! the shards' records together are exactly an unsharded run's; the
//! tables read every results file of a driver's directory.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::record::{self, EpisodeKey, EpisodeRecord, EpisodeSpec, RecordError, Results};

/// Shard `index` (0-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which, 0..count.
    pub index: usize,
    /// Of how many.
    pub count: usize,
}

impl Shard {
    /// `I/N`, 0 ≤ I < N; or `env`: Slurm's array task (`SLURM_ARRAY_TASK_ID`
    /// of `SLURM_ARRAY_TASK_COUNT`, with `SLURM_ARRAY_TASK_MIN` as the
    /// first id), or a Kubernetes Indexed Job's `JOB_COMPLETION_INDEX` of
    /// `SAMDRIVE_SHARDS`.
    pub fn parse(s: &str) -> Result<Self, String> {
        if s == "env" {
            return Self::from_env(&|k| std::env::var(k).ok());
        }
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("'{s}': expected I/N (e.g. 0/4) or env"))?;
        let index = i
            .trim()
            .parse()
            .map_err(|_| format!("'{s}': the shard index '{i}' is not a number"))?;
        let count = n
            .trim()
            .parse()
            .map_err(|_| format!("'{s}': the shard count '{n}' is not a number"))?;
        Self::new(index, count).map_err(|e| format!("'{s}': {e}"))
    }

    /// Checked: `count` ≥ 1 and `index` < `count`.
    pub fn new(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 {
            return Err("a run has at least one shard".into());
        }
        if index >= count {
            return Err(format!(
                "shard {index} of {count} does not exist (shards are 0..{count})"
            ));
        }
        Ok(Self { index, count })
    }

    /// From a scheduler's environment, read through `var`.
    pub fn from_env(var: &dyn Fn(&str) -> Option<String>) -> Result<Self, String> {
        let num = |k: &str| -> Result<Option<usize>, String> {
            var(k)
                .map(|v| {
                    v.trim()
                        .parse()
                        .map_err(|_| format!("{k}='{v}' is not a number"))
                })
                .transpose()
        };
        if let (Some(id), Some(count)) =
            (num("SLURM_ARRAY_TASK_ID")?, num("SLURM_ARRAY_TASK_COUNT")?)
        {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index = id.checked_sub(min).ok_or_else(|| {
                format!("SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}")
            })?;
            return Self::new(index, count);
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = num("SAMDRIVE_SHARDS")?.ok_or(
                "JOB_COMPLETION_INDEX is set but SAMDRIVE_SHARDS (the Job's completions) is not",
            )?;
            return Self::new(index, count);
        }
        Err("--shard env: neither SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT nor JOB_COMPLETION_INDEX/SAMDRIVE_SHARDS is set".into())
    }

    /// This shard's part of `plan`.
    pub fn of(self, plan: Vec<EpisodeSpec>) -> Vec<EpisodeSpec> {
        plan.into_iter()
            .enumerate()
            .filter(|(p, _)| p % self.count == self.index)
            .map(|(_, s)| s)
            .collect()
    }

    /// Its results file's name.
    pub fn file_name(self) -> String {
        format!("episodes.shard-{}-of-{}.jsonl", self.index, self.count)
    }
}

/// Every results file of a driver's directory: `episodes.jsonl` and the
/// shards', in name order.
pub fn result_files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n == "episodes.jsonl" || (n.starts_with("episodes.shard-") && n.ends_with(".jsonl"))
            })
        })
        .collect();
    files.sort();
    files
}

/// The records of every results file in a driver's directory
/// (`episodes.jsonl`, then the shards'), each episode once, in file order.
pub fn read_all(dir: &Path) -> Result<Vec<EpisodeRecord>, RecordError> {
    let mut seen = BTreeSet::new();
    let mut out = Vec::new();
    for f in result_files(dir) {
        for r in record::read(&f)? {
            if seen.insert(r.spec.key.clone()) {
                out.push(r);
            }
        }
    }
    Ok(out)
}

/// The results file a run of `part` (or an unsharded run) writes in a
/// driver's directory, with what the other files there hold marked done,
/// so that no episode is run twice.
pub fn open_results(dir: &Path, part: Option<Shard>) -> Result<Results, RecordError> {
    let file = part.map_or_else(|| "episodes.jsonl".to_string(), |s| s.file_name());
    let mut results = Results::open(&dir.join(&file))?;
    for other in result_files(dir) {
        if other != results.path() {
            results.mark_done(record::read(&other)?.into_iter().map(|r| r.spec.key));
        }
    }
    Ok(results)
}

/// Every record of a driver's directory (all shards' files) that `wanted`
/// plans: the tables cover the whole plan, not only what one run drove.
pub fn read_planned(
    dir: &Path,
    wanted: &BTreeSet<EpisodeKey>,
) -> Result<Vec<EpisodeRecord>, RecordError> {
    let mut recs = read_all(dir)?;
    recs.retain(|r| wanted.contains(&r.spec.key));
    Ok(recs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_i_of_n_and_names_what_is_wrong() {
        assert_eq!(Shard::parse("2/4"), Ok(Shard { index: 2, count: 4 }));
        assert!(Shard::parse("4/4").unwrap_err().contains("does not exist"));
        assert!(Shard::parse("0/0").unwrap_err().contains("at least one"));
        assert!(
            Shard::parse("a/4")
                .unwrap_err()
                .contains("'a' is not a number")
        );
        assert!(Shard::parse("3").unwrap_err().contains("expected I/N"));
    }

    #[test]
    fn reads_slurm_and_kubernetes_indices() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
        ]);
        assert_eq!(Shard::from_env(&slurm), Ok(Shard { index: 2, count: 4 }));
        let k8s = env(&[("JOB_COMPLETION_INDEX", "1"), ("SAMDRIVE_SHARDS", "3")]);
        assert_eq!(Shard::from_env(&k8s), Ok(Shard { index: 1, count: 3 }));
        let half = env(&[("JOB_COMPLETION_INDEX", "1")]);
        assert!(
            Shard::from_env(&half)
                .unwrap_err()
                .contains("SAMDRIVE_SHARDS")
        );
        assert!(Shard::from_env(&env(&[])).is_err());
    }
}
