//! What can go wrong in this crate, as types: every variant names the file
//! or directory it is about, and its message says what to do where there
//! is something to do. [`Error`] wraps the parts (data, checkpoints, the
//! episode files of `sim`, I/O, libtorch), as burn's training errors wrap
//! theirs.

use std::path::PathBuf;

/// Anything this crate's operations can fail with.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The training data is unusable.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A checkpoint, run directory, weights file or embedding cache is
    /// missing, damaged or does not fit.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Training diverged.
    #[error("{path}: the loss became {value} at step {step}")]
    Diverged {
        /// The run directory.
        path: PathBuf,
        /// The loss.
        value: f64,
        /// The step it was reached at.
        step: u64,
    },
    /// The loss plot could not be written.
    #[error("{path}: {reason}")]
    Plot {
        /// The picture's file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// An episode file is damaged.
    #[error(transparent)]
    File(#[from] sim::dataset::FileError),
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// Where.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Another run is training into the same directory.
    #[error(transparent)]
    Lock(#[from] sim::lock::LockError),
    /// libtorch refused an operation.
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// A run asked to be shipped before it finished training.
    #[error(
        "{path}: trained to step {step}, not yet {min_step}, and early stopping has not fired; \
         train it on (the same command resumes), or ship with a lower --min-step"
    )]
    Unfinished {
        /// The run directory.
        path: PathBuf,
        /// The step its latest checkpoint is at.
        step: u64,
        /// The step it was to reach.
        min_step: u64,
    },
}

/// Why a dataset (or its embeddings) cannot be trained on.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The directory cannot be listed.
    #[error("{path}: cannot list episodes: {reason}")]
    Unlistable {
        /// The dataset directory.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// An episode's frames differ in size from the earlier episodes'.
    #[error("{path}: frames are {}×{}, earlier episodes {}×{}", .size.0, .size.1, .earlier.0, .earlier.1)]
    FrameSize {
        /// The episode file.
        path: PathBuf,
        /// Its (height, width).
        size: (i64, i64),
        /// The earlier episodes' (height, width).
        earlier: (i64, i64),
    },
    /// No frames at all.
    #[error("{path}: no frames (no episode_*.sam files, or all empty)")]
    NoFrames {
        /// The dataset directory.
        path: PathBuf,
    },
    /// Embeddings for another number of frames.
    #[error("{path}: {frames} frames but {embeddings} embeddings")]
    EmbeddingCount {
        /// The dataset directory.
        path: PathBuf,
        /// Frames of the dataset.
        frames: usize,
        /// Rows of the embeddings.
        embeddings: usize,
    },
    /// A mimic (or control-mimic) network trained without the squeeze
    /// network's embeddings (or controls).
    #[error(
        "{path}: the mimic and control-mimic networks need the squeeze network's embeddings and controls (--squeeze RUN)"
    )]
    NeedsEmbeddings {
        /// The run directory.
        path: PathBuf,
    },
    /// Embeddings given to a network that does not mimic.
    #[error("{path}: only the mimic and control-mimic networks use a squeeze network's outputs")]
    UnwantedEmbeddings {
        /// The run directory.
        path: PathBuf,
    },
    /// A mimic network's validation set without its embeddings.
    #[error("{path}: the mimic network's validation needs the squeeze embeddings of this set")]
    ValidationNeedsEmbeddings {
        /// The validation dataset.
        path: PathBuf,
    },
    /// Side-task quality asked of a network without side-task decoders.
    #[error(
        "{path}: only a network that estimates the side tasks (multi-task) has a segmentation to measure"
    )]
    NoSideTasks {
        /// The dataset.
        path: PathBuf,
    },
    /// Embeddings asked of a network that is not a squeeze network.
    #[error(
        "{path}: embeddings come from a squeeze network (or a perception network, for feature mimic)"
    )]
    NotSqueeze {
        /// The dataset directory.
        path: PathBuf,
    },
    /// The background loader stopped (its error came first).
    #[error("loader: the loader thread stopped")]
    LoaderStopped,
}

/// Why a run directory, checkpoint, weights file or embedding cache
/// cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// A perception run asked for that trained another network.
    #[error("{path}: not a perception run (agent train perception)")]
    NotPerception {
        /// The run directory.
        path: PathBuf,
    },
    /// A two-stage driver whose runs are not a perception network and a
    /// squeeze network.
    #[error(
        "two-stage: {perception} must be a perception run (agent train perception) and {squeeze} a squeeze run"
    )]
    NotTwoStage {
        /// The perception run given.
        perception: PathBuf,
        /// The squeeze run given.
        squeeze: PathBuf,
    },
    /// A run directory without any checkpoint.
    #[error("{path}: no checkpoint here (stale.ckpt, best.ckpt or last.ckpt)")]
    NoCheckpoint {
        /// The run directory.
        path: PathBuf,
    },
    /// The squeeze run named for the embeddings has no checkpoint.
    #[error("{path}: no squeeze checkpoint here (train one with `agent train squeeze`)")]
    NoSqueezeCheckpoint {
        /// The squeeze run directory.
        path: PathBuf,
    },
    /// A checkpoint file that is not there.
    #[error("{path}: no such checkpoint")]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// A run's `config.ron` that does not parse.
    #[error("{path}: line {line}, column {column}: {reason}")]
    BadConfig {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong.
        reason: String,
    },
    /// A training setting out of range, given on the command line (or by
    /// the profile) rather than in a file: named by its flag.
    #[error("{run}: the setting {field} ({source_of}) {reason}", source_of = setting_source(.field))]
    BadSetting {
        /// The run directory it was meant for.
        run: PathBuf,
        /// The setting (a `config.ron` field).
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A run resumed with other settings.
    #[error(
        "{path}: this run was started with other settings; use another --out or the same settings"
    )]
    OtherSettings {
        /// The run's `config.ron`.
        path: PathBuf,
    },
    /// A weights file that cannot be read.
    #[error("{path}: cannot read backbone weights ({reason})")]
    UnreadableWeights {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Weights none of whose names a ResNet variable has.
    #[error(
        "{path}: no tensor matched a ResNet variable (expected torchvision names such as layer1.0.conv1.weight)"
    )]
    NoBackboneMatch {
        /// The file.
        path: PathBuf,
    },
    /// An embedding cache that cannot be read.
    #[error("{path}: cannot read ({reason}); delete it to recompute")]
    UnreadableCache {
        /// The cache file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// An embedding cache without one of its tensors.
    #[error("{path}: no '{name}' tensor; delete it to recompute")]
    MissingTensor {
        /// The cache file.
        path: PathBuf,
        /// The tensor.
        name: String,
    },
    /// A checkpoint that is damaged or belongs to another network.
    #[error("{path}: {what}")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        what: String,
    },
}

/// Where a training setting comes from: its `agent train` flag, or the
/// profile for those without one.
fn setting_source(field: &str) -> String {
    const FLAGS: [&str; 7] = [
        "batch",
        "hours",
        "max_steps",
        "val_every",
        "checkpoint_every",
        "seed",
        "precision",
    ];
    if FLAGS.contains(&field) {
        format!("--{}", field.replace('_', "-"))
    } else {
        "set by --profile".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_names_its_file() {
        let p = || PathBuf::from("data/train/episode_00003.sam");
        let errors: Vec<Error> = vec![
            DataError::FrameSize {
                path: p(),
                size: (88, 200),
                earlier: (96, 200),
            }
            .into(),
            DataError::EmbeddingCount {
                path: p(),
                frames: 10,
                embeddings: 9,
            }
            .into(),
            CheckpointError::BadConfig {
                path: p(),
                line: 3,
                column: 7,
                reason: "expected a number".into(),
            }
            .into(),
            CheckpointError::MissingTensor {
                path: p(),
                name: "i".into(),
            }
            .into(),
            CheckpointError::BadSetting {
                run: p(),
                field: "val_every".into(),
                reason: "must be at least 1".into(),
            }
            .into(),
            Error::Diverged {
                path: p(),
                value: f64::NAN,
                step: 12,
            },
        ];
        for e in &errors {
            assert!(
                e.to_string().starts_with("data/train/episode_00003.sam: "),
                "{e}"
            );
        }
        assert_eq!(
            errors[0].to_string(),
            "data/train/episode_00003.sam: frames are 88×200, earlier episodes 96×200"
        );
        assert!(errors[2].to_string().contains("line 3, column 7"));
    }
}
