//! The squeeze network's embeddings of every frame (`P*`, `M*`, `I*`): the
//! mimic network's targets — and its controls for every command, the
//! control mimic's. They are computed once, in eval mode, with the
//! squeeze run's weights at the checkpoint picked (by default where early
//! stopping fired, as in the original), and cached in the squeeze run directory
//! under the dataset's fingerprint, so a changed dataset or a retrained
//! squeeze network never meets stale targets.

use std::path::{Path, PathBuf};

use meter::Meter;
use tch::{Device, Tensor};

use crate::checkpoint;
use crate::data::loader::read_batch;
use crate::data::{Dataset, Needs};
use crate::model::{Arch, Model};
use crate::train::{Pick, RunDir};
use crate::{CheckpointError, DataError, Error};

pub use crate::loss::Embeddings;

/// Runs `model` (a squeeze network) over every frame of `ds`.
pub fn compute(
    model: &Model,
    ds: &Dataset,
    batch: usize,
    device: Device,
    progress: bool,
) -> Result<Embeddings, Error> {
    // A squeeze network, or (for feature mimic) a perception network,
    // which sees RGB.
    let arch = model.net.config().arch;
    if !matches!(arch, Arch::Squeeze | Arch::MultiTask) {
        return Err(DataError::NotSqueeze {
            path: ds.dir.clone(),
        }
        .into());
    }
    let bar = if progress {
        Meter::new("embed", ds.len() as u64, "frames")
    } else {
        Meter::hidden()
    };
    let mut readers = ds.readers()?;
    let needs = Needs {
        seg: arch == Arch::Squeeze,
        rgb: arch.sees_rgb(),
    };
    // The outputs are allocated whole up front and each batch is copied
    // into its rows: keeping thousands of small per-batch tensors alive
    // between the large, freed activations fragmented the heap so that
    // resident memory grew to 8.8 GB for 1.1 GB of embeddings over the
    // 10-hour set (README, "Memory over long runs").
    let n = ds.len() as i64;
    let zeros = |shape: &[i64]| Tensor::zeros(shape, (tch::Kind::Float, Device::Cpu));
    let p = zeros(&[n, crate::model::head::PERCEPTION]);
    let m = zeros(&[n, crate::model::head::EMBED]);
    let i = zeros(&[n, crate::model::head::EMBED]);
    let c = zeros(&[n, crate::model::head::BRANCHES, 3]);
    let all: Vec<usize> = (0..ds.len()).collect();
    let mut at = 0i64;
    for chunk in all.chunks(batch.max(1)) {
        let b = read_batch(ds, &mut readers, chunk, needs)?;
        let (input, _) = b.to_device(device);
        let out = tch::no_grad(|| model.net.forward_t(&input, false));
        let len = chunk.len() as i64;
        // `copy_` converts kind and device itself.
        for (dst, src) in [
            (&p, &out.p),
            (&m, &out.m),
            (&i, &out.i),
            (&c, &out.branches),
        ] {
            dst.narrow(0, at, len).copy_(src);
        }
        at += len;
        bar.inc(chunk.len() as u64);
    }
    bar.finish();
    Ok(Embeddings {
        p,
        m,
        i,
        c: Some(c),
    })
}

/// The cache file of `ds` in the squeeze run `squeeze`, for the weights
/// of `step`.
pub fn cache_path(squeeze: &Path, ds: &Dataset, step: u64) -> PathBuf {
    squeeze
        .join("embeddings")
        .join(format!("{}-step{step}.ot", ds.fingerprint()))
}

/// The embeddings in the cache file `path`, when they are `frames` of
/// them (`None`: a cache of another dataset's size, or one written before
/// the squeeze network's controls were kept, to be recomputed). A damaged
/// file, a missing tensor, or tensors of the wrong kind or shape are
/// errors naming the file.
pub fn read_cache(path: &Path, frames: usize) -> Result<Option<Embeddings>, Error> {
    let named = crate::archive::load(path).map_err(|e| CheckpointError::UnreadableCache {
        path: path.to_path_buf(),
        reason: e,
    })?;
    let get = |k: &str, width: i64| {
        let t = named
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, t)| t.shallow_clone())
            .ok_or_else(|| CheckpointError::MissingTensor {
                path: path.to_path_buf(),
                name: k.to_string(),
            })?;
        if t.kind() != tch::Kind::Float || t.dim() != 2 || t.size()[1] != width {
            return Err(CheckpointError::UnreadableCache {
                path: path.to_path_buf(),
                reason: format!(
                    "'{k}' is {:?} of shape {:?}, embeddings are float of shape [frames, {width}]",
                    t.kind(),
                    t.size()
                ),
            });
        }
        Ok(t)
    };
    if !named.iter().any(|(n, _)| n == "c") {
        return Ok(None);
    }
    let branches = crate::model::head::BRANCHES;
    let c = get("c", branches * 3)?.view([-1, branches, 3]);
    let e = Embeddings {
        p: get("p", crate::model::head::PERCEPTION)?,
        m: get("m", crate::model::head::EMBED)?,
        i: get("i", crate::model::head::EMBED)?,
        c: Some(c),
    };
    let n = e.p.size()[0];
    if e.m.size()[0] != n || e.i.size()[0] != n || e.c.as_ref().is_some_and(|c| c.size()[0] != n) {
        return Err(CheckpointError::UnreadableCache {
            path: path.to_path_buf(),
            reason: "its tensors have different frame counts".into(),
        }
        .into());
    }
    Ok((n == frames as i64).then_some(e))
}

/// The embeddings of `ds` by the squeeze run in `squeeze` at checkpoint
/// `pick`: read from the cache, or computed and cached. The cache is keyed
/// by the step of the weights, so each checkpoint has its own.
pub fn cached(
    squeeze: &Path,
    pick: Pick,
    ds: &Dataset,
    device: Device,
    progress: bool,
) -> Result<Embeddings, Error> {
    let run = RunDir(squeeze.to_path_buf());
    if run.checkpoint(pick).is_none() {
        return Err(CheckpointError::NoSqueezeCheckpoint {
            path: squeeze.to_path_buf(),
        }
        .into());
    }
    let (config, model, prog) = run.load_model(device, pick)?;
    let path = cache_path(squeeze, ds, prog.step);
    if path.exists()
        && let Some(e) = read_cache(&path, ds.len())?
    {
        return Ok(e);
    }
    // One writer per cache: a second process computing the same one is
    // refused (naming the first) rather than racing it; readers of a
    // finished cache take no lock. The label names the work, not the
    // command: `agent embed` and `agent train mimic` both compute caches.
    let _lock = sim::lock::OutputLock::file(&path, "computing these squeeze embeddings")?;
    if path.exists()
        && let Some(e) = read_cache(&path, ds.len())?
    {
        return Ok(e);
    }
    let e = compute(&model, ds, config.batch, device, progress)?;
    // Controls are stored flat, (N, 12), as 2-D like the embeddings.
    let c = e.c.as_ref().map(|c| c.view([c.size()[0], -1]));
    let mut tensors = vec![("p", &e.p), ("m", &e.m), ("i", &e.i)];
    tensors.extend(c.as_ref().map(|c| ("c", c)));
    checkpoint::save_tensors(&path, &tensors)?;
    Ok(e)
}
