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

use crate::record::{self, EpisodeKey, EpisodeRecord, RecordError, Results};
/// The shard itself is sim's (collections shard too); re-exported here.
pub use sim::shard::Shard;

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
