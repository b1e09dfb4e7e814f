//! Shipped networks: a trained run reduced to what drives — its settings
//! and one checkpoint of weights, no optimizer state — with a provenance
//! record, in a folder under `models/` that the benchmark drives by name
//! (`--driver sam`).
//!
//! A shipped folder is itself a run directory (`config.ron` +
//! `stale.ckpt`), so everything that loads runs loads it; `provenance.ron`
//! says where the weights came from.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::Device;

use crate::Error;
use crate::checkpoint;
use crate::train::{Pick, RunDir};

/// Where a shipped network came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The run directory it was trained in.
    pub run: String,
    /// Which of the run's checkpoints was shipped.
    pub checkpoint: Pick,
    /// The training step of the shipped weights.
    pub step: u64,
    /// The validation score at that step (the original's), if validated.
    pub validation: Option<f64>,
    /// Whether early stopping had fired (else `step` is the step bound).
    pub stopped_early: bool,
    /// Every validation round of the run: (step, score).
    pub validations: Vec<(u64, f64)>,
    /// The commit the code was at when shipped (`git rev-parse HEAD`).
    pub commit: Option<String>,
    /// Free-form facts given when shipping (commands, data, wall time,
    /// machine).
    pub notes: Vec<String>,
}

/// The folder of the shipped network `name` (`models/<name>`), beside the
/// workspace's towns and suites.
pub fn shipped_dir(name: &str) -> PathBuf {
    sim::assets::data_root().join("models").join(name)
}

/// Writes the run `run`'s checkpoint `pick` (weights only) and settings to
/// `out`, with its provenance; returns the provenance.
///
/// With `min_step`, a run that has neither reached that step nor stopped
/// early is refused before anything is written: a training run that was
/// killed (or is still going) must not be shipped as if it had finished.
pub fn ship(
    run: &Path,
    pick: Pick,
    out: &Path,
    notes: &[String],
    min_step: Option<u64>,
) -> Result<Provenance, Error> {
    let dir = RunDir(run.to_path_buf());
    let (config, model, progress) = dir.load_model(Device::Cpu, pick)?;
    // How far the run got, and its whole validation history, are in the
    // latest checkpoint (a best or stale one holds the rounds up to its own);
    // read it again only when it is not the one just loaded.
    let last = dir.last();
    let latest = if last.exists() && dir.checkpoint(pick).as_ref() != Some(&last) {
        checkpoint::load(&last)?.progress
    } else {
        progress.clone()
    };
    if let Some(min_step) = min_step.filter(|&m| !latest.stopped && latest.step < m) {
        return Err(Error::Unfinished {
            path: run.to_path_buf(),
            step: latest.step,
            min_step,
        });
    }
    let history = latest.validations;
    std::fs::create_dir_all(out).map_err(|e| Error::Io {
        path: out.to_path_buf(),
        source: e,
    })?;
    let shipped = RunDir(out.to_path_buf());
    let write = |path: PathBuf, text: String| {
        sim::fsutil::write_atomic(&path, text.as_bytes()).map_err(|e| Error::Io { path, source: e })
    };
    let pretty = ron::ser::PrettyConfig::default();
    write(
        shipped.config(),
        ron::ser::to_string_pretty(&config, pretty.clone()).expect("config serialises"),
    )?;
    checkpoint::save(&shipped.stale(), &model, None, &progress, &[])?;
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let p = Provenance {
        run: run.display().to_string(),
        checkpoint: pick,
        step: progress.step,
        validation: history.iter().find(|v| v.0 == progress.step).map(|v| v.1),
        stopped_early: progress.stopped,
        validations: history,
        commit,
        notes: notes.to_vec(),
    };
    write(
        out.join("provenance.ron"),
        ron::ser::to_string_pretty(&p, pretty).expect("provenance serialises"),
    )?;
    Ok(p)
}
