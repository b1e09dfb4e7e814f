//! Two results folders compared under a suite's scores: what `bench
//! compare` prints and `samdrive.bench.compare` returns, one code path for
//! both (the pairing itself is [`crate::pairs`]).

use std::path::{Path, PathBuf};

use crate::lead_map::{self, LeadMapError};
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
    #[error("{}", no_pairs(.a, .b, *.reps, .suite))]
    NoPairs {
        /// The first folder.
        a: PathBuf,
        /// The second folder.
        b: PathBuf,
        /// The repetitions asked for, if any.
        reps: Option<(u32, u32)>,
        /// The suite's name.
        suite: String,
    },
    /// A map of the routes' leads cannot be drawn.
    #[error(transparent)]
    Map(#[from] LeadMapError),
    /// A map cannot be written.
    #[error("writing {0}: {1}")]
    Write(PathBuf, #[source] std::io::Error),
}

/// The message of [`CompareError::NoPairs`]: what a pair must share.
fn no_pairs(a: &Path, b: &Path, reps: Option<(u32, u32)>, suite: &str) -> String {
    let (a, b) = (a.display(), b.display());
    match reps {
        Some((ra, rb)) => format!(
            "{a} (repetition {ra}) and {b} (repetition {rb}): no episode of one has a partner in the other (same condition, traffic, weather, route in suite {suite}); does each have that repetition?"
        ),
        None => format!(
            "{a} and {b}: no episode of one has a partner in the other (same condition, traffic, weather, route, repetition and traffic seed in suite {suite})"
        ),
    }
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

    /// Writes each score's map of who is ahead on which route, one PNG per
    /// town, as `DIR/<score>-<town>.png` ([`crate::lead_map`]); returns
    /// the files written. Every map is drawn before the first is written,
    /// so a route that cannot be drawn leaves `DIR` as it was.
    pub fn write_maps(&self, dir: &Path) -> Result<Vec<PathBuf>, CompareError> {
        let maps = lead_map::draw(&self.pairings, &self.a, &self.b)?;
        std::fs::create_dir_all(dir).map_err(|e| CompareError::Write(dir.to_path_buf(), e))?;
        let mut written = Vec::new();
        for m in maps {
            // A suite may name its towns by path: the file takes the stem.
            let town = Path::new(&m.town)
                .file_stem()
                .map_or(m.town.clone(), |s| s.to_string_lossy().into_owned());
            let path = dir.join(format!("{}-{town}.png", m.score.name()));
            sim::fsutil::write_png(&path, &m.image)
                .map_err(|e| CompareError::Write(path.clone(), e))?;
            written.push(path);
        }
        Ok(written)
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
            reps: req.reps,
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
    match rep {
        Some(r) => format!("{base} (rep {r})"),
        None => base,
    }
}
