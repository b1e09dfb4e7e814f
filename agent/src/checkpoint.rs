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
    // In name order: the variable store is a hash map, and the same
    // weights must give the same file, byte for byte.
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let json = serde_json::to_vec(progress).expect("progress serialises");
    named.push((PROGRESS.into(), Tensor::from_slice(&json)));
    named.push((LOSSES.into(), Tensor::from_slice(losses)));
    save_tensors(path, &named)
}

/// Writes named tensors to `path` as one file: serialised in memory, then
/// written to a temporary name beside it, synced and renamed
/// ([`sim::fsutil::write_atomic`]), so a reader never sees half a file.
/// libtorch does not write the file itself: its archive writer, failing
/// mid-file (a full disk), throws from a destructor and aborts the process;
/// here a failed write is an error naming the file, and the temporary file
/// is removed. Checkpoints and the embedding cache both go through here.
pub fn save_tensors<S: AsRef<str>, T: AsRef<Tensor>>(
    path: &Path,
    named: &[(S, T)],
) -> Result<(), Error> {
    let bytes = serialise(path, named)?;
    sim::fsutil::write_atomic(path, &bytes).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

/// The archive's bytes, written by libtorch into an anonymous memory file
/// (Linux: `memfd`), which no full disk can cut short. libtorch is given
/// the file through a symbolic link named `archive` beside `path`,
/// because it names the archive's members after the file it writes (a
/// fixed name keeps the bytes the same from run to run). tch's stream
/// writer is not used: it makes a slice from the null pointer libtorch
/// passes, which is undefined behaviour.
#[cfg(target_os = "linux")]
fn serialise<S: AsRef<str>, T: AsRef<Tensor>>(
    path: &Path,
    named: &[(S, T)],
) -> Result<Vec<u8>, Error> {
    use std::io::{Read, Seek, SeekFrom};
    use std::os::fd::AsRawFd;
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |e| Error::Io { path: p, source: e }
    };
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mem = memfd::MemfdOptions::default()
        .create("samdrive-archive")
        .map_err(|e| err(path, format!("cannot create a memory file: {e}")))?;
    let mut file = mem.into_file();
    let link_dir = dir.join(format!(".archive.{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&link_dir);
    std::fs::create_dir(&link_dir).map_err(io(&link_dir))?;
    let link = link_dir.join("archive");
    let saved = std::os::unix::fs::symlink(format!("/proc/self/fd/{}", file.as_raw_fd()), &link)
        .map_err(io(&link))
        .and_then(|()| Tensor::save_multi(named, &link).map_err(|e| err(path, e.to_string())));
    let _ = std::fs::remove_dir_all(&link_dir);
    saved?;
    let mut bytes = Vec::new();
    file.seek(SeekFrom::Start(0))
        .and_then(|_| file.read_to_end(&mut bytes))
        .map_err(io(path))?;
    Ok(bytes)
}

/// The archive's bytes, written by libtorch to a temporary file (on a full
/// disk libtorch may abort here; Linux avoids that through a memory file).
#[cfg(not(target_os = "linux"))]
fn serialise<S: AsRef<str>, T: AsRef<Tensor>>(
    path: &Path,
    named: &[(S, T)],
) -> Result<Vec<u8>, Error> {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    let saved = Tensor::save_multi(named, &tmp).map_err(|e| err(&tmp, e.to_string()));
    let bytes = saved.and_then(|()| {
        std::fs::read(&tmp).map_err(|e| Error::Io {
            path: tmp.clone(),
            source: e,
        })
    });
    let _ = std::fs::remove_file(&tmp);
    bytes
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
    let named: BTreeMap<String, Tensor> = crate::archive::load(path)
        .map_err(|e| err(path, e))?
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
