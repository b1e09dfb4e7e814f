//! Checkpoints: the model's variables, the optimizer's moments and the
//! training progress, in one file written to a temporary name and renamed,
//! so a kill at any moment leaves the previous checkpoint intact.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use crate::model::Model;
use crate::optim::Adam;
use crate::{CheckpointError, Error};

/// Training progress, saved with the tensors.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Steps done.
    pub step: u64,
    /// The learning rate now.
    pub lr: f64,
    /// Validation results so far: (step, metric).
    pub validations: Vec<(u64, f64)>,
    /// Step of the best validation, whose weights are in `best.ckpt`.
    pub best_step: Option<u64>,
    /// Set when early stopping ended the run.
    pub stopped: bool,
    /// Sums of the losses since the last metrics line, so a run resumed
    /// mid-interval writes the line the uninterrupted run would have.
    #[serde(default)]
    pub pending: Pending,
}

/// Loss sums over the current logging interval.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pending {
    /// Steps summed.
    pub n: u64,
    /// Total loss.
    pub loss: f64,
    /// Control part.
    pub control: f64,
    /// Speed part.
    pub speed: f64,
    /// Mimic part.
    pub mimic: f64,
}

impl Pending {
    /// Adds one step's losses.
    pub fn add(&mut self, loss: f64, control: f64, speed: f64, mimic: f64) {
        self.n += 1;
        self.loss += loss;
        self.control += control;
        self.speed += speed;
        self.mimic += mimic;
    }
}

const PROGRESS: &str = "progress.json";
const LOSSES: &str = "progress.losses";

fn err(path: &Path, what: impl Into<String>) -> Error {
    CheckpointError::Damaged {
        path: path.to_path_buf(),
        what: what.into(),
    }
    .into()
}

/// A tensor of its own on the CPU, laid out plainly: training keeps
/// variables as (possibly permuted) views into one flat buffer, and a
/// file should hold each variable, not the buffer behind it.
fn owned(t: &Tensor) -> Tensor {
    t.detach().to_device(tch::Device::Cpu).contiguous().copy()
}

/// Writes `path` atomically: model, optimizer (when given), progress and
/// the recent training losses (the learning-rate schedule's history).
pub fn save(
    path: &Path,
    model: &Model,
    adam: Option<&Adam>,
    progress: &Progress,
    losses: &[f32],
) -> Result<(), Error> {
    let mut named: Vec<(String, Tensor)> = model
        .vs
        .variables()
        .into_iter()
        .map(|(k, t)| (format!("model.{k}"), owned(&t)))
        .collect();
    if let Some(a) = adam {
        named.extend(a.state().into_iter().map(|(k, t)| (k, owned(&t))));
    }
    let json = serde_json::to_vec(progress).expect("progress serialises");
    named.push((PROGRESS.into(), Tensor::from_slice(&json)));
    named.push((LOSSES.into(), Tensor::from_slice(losses)));
    save_tensors(path, &named)
}

/// Writes named tensors to `path` as one file: to a temporary name beside
/// it, synced, then renamed, so a reader never sees half a file. Checkpoints
/// and the embedding cache both go through here.
pub fn save_tensors<S: AsRef<str>, T: AsRef<Tensor>>(
    path: &Path,
    named: &[(S, T)],
) -> Result<(), Error> {
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |e| Error::Io { path: p, source: e }
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    Tensor::save_multi(named, &tmp).map_err(|e| err(&tmp, e.to_string()))?;
    std::fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// A checkpoint read back.
#[derive(Debug)]
pub struct Loaded {
    /// Progress when it was written.
    pub progress: Progress,
    /// The schedule's loss history.
    pub losses: Vec<f32>,
    named: BTreeMap<String, Tensor>,
    path: PathBuf,
}

/// Reads a checkpoint.
pub fn load(path: &Path) -> Result<Loaded, Error> {
    if !path.exists() {
        return Err(CheckpointError::Missing {
            path: path.to_path_buf(),
        }
        .into());
    }
    let named: BTreeMap<String, Tensor> = Tensor::load_multi(path)
        .map_err(|e| err(path, format!("cannot read ({e})")))?
        .into_iter()
        .collect();
    let json = named
        .get(PROGRESS)
        .ok_or_else(|| err(path, "no progress record (not a samdrive checkpoint?)"))?;
    let bytes: Vec<u8> = Vec::try_from(json.to_kind(Kind::Uint8))
        .map_err(|e: tch::TchError| err(path, e.to_string()))?;
    let progress: Progress =
        serde_json::from_slice(&bytes).map_err(|e| err(path, format!("progress record: {e}")))?;
    let losses = match named.get(LOSSES) {
        Some(t) => Vec::try_from(t.to_kind(Kind::Float))
            .map_err(|e: tch::TchError| err(path, e.to_string()))?,
        None => Vec::new(),
    };
    Ok(Loaded {
        progress,
        losses,
        named,
        path: path.to_path_buf(),
    })
}

impl Loaded {
    /// Copies the weights into `model`; every variable must be present with
    /// its shape.
    pub fn restore_model(&self, model: &mut Model) -> Result<(), Error> {
        let vars = model.vs.variables();
        for (k, mut t) in vars {
            let src = self.named.get(&format!("model.{k}")).ok_or_else(|| {
                err(
                    &self.path,
                    format!("no weights for '{k}' (another network?)"),
                )
            })?;
            if src.size() != t.size() {
                return Err(err(
                    &self.path,
                    format!(
                        "'{k}' has shape {:?}, the network {:?}",
                        src.size(),
                        t.size()
                    ),
                ));
            }
            tch::no_grad(|| t.copy_(src));
        }
        Ok(())
    }

    /// Restores the optimizer's moments.
    pub fn restore_adam(&self, adam: &mut Adam) -> Result<(), Error> {
        adam.load_state(&self.named).map_err(|e| err(&self.path, e))
    }
}
