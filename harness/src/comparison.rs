//! Two results folders compared under a suite's scores: what `bench
//! compare` prints and `samdrive.bench.compare` returns, one code path for
//! both (the pairing itself is [`crate::pairs`]).

use std::path::{Path, PathBuf};

use crate::pairs::{self, Pairing, Side};
use crate::record::{EpisodeRecord, RecordError};
use crate::report;
use crate::shard;
use crate::suite::{Suite, SuiteError};
use crate::table::Score;

/// Why two folders cannot be compared.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// Records could not be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The suite could not be read.
    #[error(transparent)]
    Suite(#[from] SuiteError),
    /// A folder holds no records.
    #[error("{0}: no episodes.jsonl with records (a driver's folder under results/<suite>/)")]
    NoRecords(PathBuf),
    /// No episode of one side has a partner in the other.
    #[error(
        "{a} and {b}: no episode of one has a partner in the other (same condition, traffic, weather, route{seed} in suite {suite})"
    )]
    NoPairs {
        /// The first folder.
        a: PathBuf,
        /// The second folder.
        b: PathBuf,
        /// What else a pair must share, as the message says it.
        seed: &'static str,
        /// The suite's name.
        suite: String,
    },
}

/// What to compare: two folders, optionally one repetition of each.
#[derive(Clone, Debug)]
pub struct Request<'a> {
    /// The first driver's results folder.
    pub a: &'a Path,
    /// The second's (the same folder with `reps` compares repetitions).
    pub b: &'a Path,
    /// One repetition of each side (0-based); episodes then pair on
    /// route, weather and traffic task alone.
    pub reps: Option<(u32, u32)>,
    /// The scores to judge (the suite's own when empty).
    pub scores: &'a [Score],
    /// The suite the results are of.
    pub suite: &'a str,
}

/// The two sides' pairings, one per score that has pairs.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// The first side's name: its folder's, with the repetition if chosen.
    pub a: String,
    /// The second side's.
    pub b: String,
    /// One pairing per score with at least one pair, in the asked order.
    pub pairings: Vec<Pairing>,
    /// Scores asked for that had no pair.
    pub without_pairs: Vec<Score>,
}

impl Comparison {
    /// Every pairing's markdown, one after another.
    pub fn markdown(&self) -> String {
        self.pairings
            .iter()
            .map(|p| p.markdown(&self.a, &self.b) + "\n")
            .collect()
    }
}

/// Reads both folders and pairs their episodes under each score.
pub fn compare(req: &Request) -> Result<Comparison, CompareError> {
    let suite = Suite::named(req.suite)?;
    let (a, b) = (records(req.a)?, records(req.b)?);
    let scores = if req.scores.is_empty() {
        report::suite_scores(req.suite)
    } else {
        req.scores.to_vec()
    };
    let (rep_a, rep_b) = req.reps.unzip();
    let (mut pairings, mut without_pairs) = (Vec::new(), Vec::new());
    for score in scores {
        let p = pairs::pair(
            &suite,
            score,
            score.tasks(),
            Side {
                records: &a,
                rep: rep_a,
            },
            Side {
                records: &b,
                rep: rep_b,
            },
        );
        if p.total.pairs() == 0 {
            without_pairs.push(score);
        } else {
            pairings.push(p);
        }
    }
    if pairings.is_empty() {
        return Err(CompareError::NoPairs {
            a: req.a.to_path_buf(),
            b: req.b.to_path_buf(),
            seed: if req.reps.is_some() {
                ""
            } else {
                ", repetition and traffic seed"
            },
            suite: req.suite.to_string(),
        });
    }
    Ok(Comparison {
        a: side_name(req.a, rep_a),
        b: side_name(req.b, rep_b),
        pairings,
        without_pairs,
    })
}

/// A folder's records; an error naming it when it has none.
fn records(dir: &Path) -> Result<Vec<EpisodeRecord>, CompareError> {
    let recs = shard::read_all(dir)?;
    if recs.is_empty() {
        return Err(CompareError::NoRecords(dir.to_path_buf()));
    }
    Ok(recs)
}

/// A side's name in the tables: its folder's last part, and the
/// repetition when one is chosen.
fn side_name(dir: &Path, rep: Option<u32>) -> String {
    let base = dir.file_name().map_or_else(
        || dir.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    rep.map_or(base.clone(), |r| format!("{base} (rep {r})"))
}
