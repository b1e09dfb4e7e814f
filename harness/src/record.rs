//! Episode results: one JSON line per finished episode in
//! `results/<suite>/<driver>/episodes.jsonl`, appended as each episode
//! ends, so a killed run resumes where it stopped and a finished one is
//! not run again.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use sim::world::Collisions;

use crate::judge::{Counts, End};

/// Which episode of a suite run: unique within a results file.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct EpisodeKey {
    /// Condition name.
    pub condition: String,
    /// Task name.
    pub task: String,
    /// Weather id.
    pub weather: u8,
    /// Index in the task's pose list.
    pub pose: usize,
    /// Repetition (each has its own traffic seeds).
    pub rep: u32,
}

/// One episode to run: its key and the world it is driven in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSpec {
    /// Its key in the results.
    #[serde(flatten)]
    pub key: EpisodeKey,
    /// Town.
    pub town: String,
    /// Start spawn point.
    pub start: usize,
    /// Goal spawn point.
    pub goal: usize,
    /// NPC vehicles.
    pub vehicles: usize,
    /// Pedestrians.
    pub pedestrians: usize,
    /// World seed.
    pub seed: u64,
}

/// One finished episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Which episode, and its world.
    #[serde(flatten)]
    pub spec: EpisodeSpec,
    /// How it ended.
    pub end: End,
    /// Reached the goal in time (and, where collisions end episodes,
    /// without one).
    pub success: bool,
    /// Planned route length, m.
    pub route_m: f64,
    /// Time limit, s.
    pub timeout_s: f64,
    /// Simulated time at the end, s.
    pub time_s: f64,
    /// Straight-line distance to the goal at the start, m.
    pub initial_distance_m: f64,
    /// … and at the end.
    pub final_distance_m: f64,
    /// Distance driven, km.
    pub driven_km: f64,
    /// Infractions.
    pub counts: Counts,
    /// Accumulated collision intensity, N·s.
    pub intensity: Collisions,
}

/// Why results cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// I/O.
    #[error("{0}: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// A damaged line (not the last, which a kill may have cut).
    #[error("{0}:{1}: not an episode record: {2}")]
    Parse(PathBuf, usize, String),
    /// Another run is writing the same results file.
    #[error(transparent)]
    Lock(#[from] sim::lock::LockError),
}

/// Reads a results file; a cut last line (a kill mid-write) is dropped.
pub fn read(path: &Path) -> Result<Vec<EpisodeRecord>, RecordError> {
    parse(path, &read_text(path)?)
}

/// The file's text; empty when it does not exist.
fn read_text(path: &Path) -> Result<String, RecordError> {
    match std::fs::read_to_string(path) {
        Ok(t) => Ok(t),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(String::new()),
        Err(e) => Err(RecordError::Io(path.to_path_buf(), e)),
    }
}

/// The records of a results file's `text` (`path` names it in errors).
fn parse(path: &Path, text: &str) -> Result<Vec<EpisodeRecord>, RecordError> {
    let lines: Vec<&str> = text.lines().collect();
    let complete = text.ends_with('\n');
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str(line) {
            Ok(r) => out.push(r),
            Err(_) if i + 1 == lines.len() && !complete => break,
            Err(e) => return Err(RecordError::Parse(path.to_path_buf(), i + 1, e.to_string())),
        }
    }
    Ok(out)
}

/// An open results file that finished episodes are appended to.
#[derive(Debug)]
pub struct Results {
    path: PathBuf,
    file: Mutex<std::fs::File>,
    done: BTreeSet<EpisodeKey>,
    /// The records already there.
    pub records: Vec<EpisodeRecord>,
    /// Held while open: one writer per results file.
    _lock: sim::lock::OutputLock,
}

impl Results {
    /// Opens (or creates) `path`, rewriting it without a cut last line.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let io = |e| RecordError::Io(path.to_path_buf(), e);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| RecordError::Io(dir.to_path_buf(), e))?;
        }
        let lock = sim::lock::OutputLock::file(path, "bench")?;
        let text = read_text(path)?;
        let records = parse(path, &text)?;
        let mut clean = Vec::new();
        for r in &records {
            serde_json::to_writer(&mut clean, r).expect("records serialise");
            clean.push(b'\n');
        }
        if !path.exists() || text.as_bytes() != clean.as_slice() {
            sim::fsutil::write_atomic(path, &clean).map_err(io)?;
        }
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(io)?;
        Ok(Self {
            path: path.to_path_buf(),
            file: Mutex::new(file),
            done: records.iter().map(|r| r.spec.key.clone()).collect(),
            records,
            _lock: lock,
        })
    }

    /// Counts `keys` (recorded in other files, e.g. other shards') as done,
    /// so a run does not repeat them.
    pub fn mark_done(&mut self, keys: impl IntoIterator<Item = EpisodeKey>) {
        self.done.extend(keys);
    }

    /// Whether `key` is already recorded.
    pub fn has(&self, key: &EpisodeKey) -> bool {
        self.done.contains(key)
    }

    /// Appends one record as a single write, synced.
    pub fn append(&self, r: &EpisodeRecord) -> Result<(), RecordError> {
        let mut line = serde_json::to_vec(r).expect("records serialise");
        line.push(b'\n');
        let mut f = self.file.lock().expect("no panics while holding it");
        f.write_all(&line)
            .and_then(|_| f.sync_data())
            .map_err(|e| RecordError::Io(self.path.clone(), e))
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Made-up episodes for the tests of this crate's modules.
#[cfg(test)]
pub(crate) mod fixture {
    use super::{EpisodeKey, EpisodeRecord, EpisodeSpec};
    use crate::judge::End;

    /// Episode `pose` of Training × Empty, first repetition, in Town01.
    pub fn spec(pose: usize) -> EpisodeSpec {
        EpisodeSpec {
            key: EpisodeKey {
                condition: "Training".into(),
                task: "Empty".into(),
                weather: 1,
                pose,
                rep: 0,
            },
            town: "Town01".into(),
            start: 0,
            goal: 1,
            vehicles: 0,
            pedestrians: 0,
            seed: 0,
        }
    }

    /// Its record at `time_s` of a 100 s budget: the goal before that,
    /// the timeout at it.
    pub fn ended(spec: &EpisodeSpec, time_s: f64) -> EpisodeRecord {
        let success = time_s < 100.0;
        EpisodeRecord {
            spec: spec.clone(),
            end: if success { End::Success } else { End::Timeout },
            success,
            route_m: 100.0,
            timeout_s: 100.0,
            time_s,
            initial_distance_m: 90.0,
            final_distance_m: 1.0,
            driven_km: 0.1,
            counts: Default::default(),
            intensity: Default::default(),
        }
    }
}
