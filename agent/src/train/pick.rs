//! Which of a run's checkpoints drives and gives the embeddings.
//!
//! The original (`coil_core/validate.py`) evaluates, and computes the
//! mimic targets with, the checkpoint at which early stopping fired: the
//! validation round after which the score had not clearly fallen for three
//! rounds (the "stale" point), not the round with the lowest score. That is
//! the default here; the best round and the latest weights are options.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::RunDir;

/// A choice among a run's checkpoints.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
pub enum Pick {
    /// Where early stopping fired (`stale.ckpt`); a run that has not
    /// stopped yet (still training, or ended at its step bound) gives its
    /// latest weights.
    #[default]
    Stale,
    /// The lowest validation score (`best.ckpt`).
    Best,
    /// The latest weights (`last.ckpt`).
    Last,
}

impl Pick {
    /// Every choice.
    pub const ALL: [Pick; 3] = [Pick::Stale, Pick::Best, Pick::Last];

    /// Its name on the command line and in result names.
    pub fn name(self) -> &'static str {
        match self {
            Pick::Stale => "stale",
            Pick::Best => "best",
            Pick::Last => "last",
        }
    }
}

impl std::str::FromStr for Pick {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Pick::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown checkpoint '{s}': expected stale, best or last"))
    }
}

impl std::fmt::Display for Pick {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl RunDir {
    /// The file `pick` names in this run, falling back to `last.ckpt`
    /// where the picked one does not exist yet (no validation ran, or
    /// early stopping has not fired); `None` when the run has no
    /// checkpoint at all.
    pub fn checkpoint(&self, pick: Pick) -> Option<PathBuf> {
        let wanted = match pick {
            Pick::Stale => self.stale(),
            Pick::Best => self.best(),
            Pick::Last => self.last(),
        };
        [wanted, self.last()].into_iter().find(|p| p.exists())
    }
}
