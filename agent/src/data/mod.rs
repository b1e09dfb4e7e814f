//! Training data: the collector's episode files, indexed frame by frame,
//! sampled into batches by a background loader.

pub mod loader;
pub mod synthetic;

use std::path::{Path, PathBuf};

use sim::Command;
use sim::dataset::{EpisodeReader, Frame};
use tch::{Device, Kind, Tensor};

use crate::loss::Targets;
use crate::model::Input;
use crate::{DataError, Error};

/// Frames per hour at the collector's 10 Hz.
pub const FRAMES_PER_HOUR: f64 = 36_000.0;

/// (N) 1.0 where a frame's global index lies in the first `hours` of the
/// dataset (the collector's order), else 0.0: the frames whose side-task
/// annotations the `--mimic-hours` ablation keeps.
pub fn annotated(index: &Tensor, hours: f64) -> Tensor {
    let limit = (hours * FRAMES_PER_HOUR).round() as i64;
    index.lt(limit).to_kind(Kind::Float)
}

/// The frames of a collected dataset, in episode order.
///
/// A frame's position in this order is its global index, which keys the
/// cached squeeze embeddings, so the index must not depend on anything but
/// the files (and the hour limit).
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The directory read.
    pub dir: PathBuf,
    /// Episode files, in the collector's order.
    pub files: Vec<PathBuf>,
    /// (file, frame within the file) of each global frame index.
    pub frames: Vec<(u32, u32)>,
    /// Total bytes of the files read: part of the fingerprint.
    bytes: u64,
    /// Frame height and width.
    pub shape: (i64, i64),
}

impl Dataset {
    /// Indexes the episodes of `dir`, in order, until `hours` of frames
    /// (all of them when `None`), as SAM loads its 10 hours.
    pub fn open(dir: &Path, hours: Option<f64>) -> Result<Self, Error> {
        let list = sim::dataset::episodes(dir).map_err(|e| DataError::Unlistable {
            path: dir.to_path_buf(),
            reason: e.to_string(),
        })?;
        let limit = hours.map(|h| (h * FRAMES_PER_HOUR).round() as usize);
        let mut files = Vec::new();
        let mut frames = Vec::new();
        let mut bytes = 0;
        let mut shape = None;
        for (_, path) in list {
            if limit.is_some_and(|l| frames.len() >= l) {
                break;
            }
            let r = EpisodeReader::open(&path)?;
            let s = (r.meta.height as i64, r.meta.width as i64);
            let earlier = *shape.get_or_insert(s);
            if earlier != s {
                return Err(DataError::FrameSize {
                    path,
                    size: s,
                    earlier,
                }
                .into());
            }
            bytes += std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            let f = files.len() as u32;
            frames.extend((0..r.len() as u32).map(|i| (f, i)));
            files.push(path);
        }
        if let Some(l) = limit {
            frames.truncate(l);
        }
        let Some(shape) = shape.filter(|_| !frames.is_empty()) else {
            return Err(DataError::NoFrames {
                path: dir.to_path_buf(),
            }
            .into());
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            files,
            frames,
            bytes,
            shape,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when there are no frames (never, for an opened dataset).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Hours of driving.
    pub fn hours(&self) -> f64 {
        self.len() as f64 / FRAMES_PER_HOUR
    }

    /// Identifies this exact selection of files and frames: embedding
    /// caches are keyed by it, so a changed dataset is never matched with
    /// stale embeddings.
    pub fn fingerprint(&self) -> String {
        let mut h = crc32fast::Hasher::new();
        for f in &self.files {
            h.update(f.file_name().unwrap_or_default().as_encoded_bytes());
        }
        h.update(&self.bytes.to_le_bytes());
        h.update(&(self.frames.len() as u64).to_le_bytes());
        format!("{:08x}-{}", h.finalize(), self.frames.len())
    }

    /// Opens a reader per file.
    pub fn readers(&self) -> Result<Vec<EpisodeReader>, Error> {
        self.files
            .iter()
            .map(|p| EpisodeReader::open(p).map_err(Error::from))
            .collect()
    }
}

/// Which parts of a frame a batch needs: decoding only what is used keeps
/// the loader ahead of the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Needs {
    /// Segmentation labels.
    pub seg: bool,
    /// Camera RGB.
    pub rgb: bool,
}

/// A batch on the CPU, as plain arrays.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Frames in the batch.
    pub n: usize,
    /// Frame height and width.
    pub shape: (i64, i64),
    /// (n, H, W) labels, when needed.
    pub seg: Vec<u8>,
    /// (n, H, W, 3) RGB, when needed.
    pub rgb: Vec<u8>,
    /// (n) speed, m/s.
    pub speed: Vec<f32>,
    /// (n, 3) intentions [traffic light, vehicle, pedestrian].
    pub intentions: Vec<f32>,
    /// (n, 3) expert steer, throttle, brake.
    pub controls: Vec<f32>,
    /// (n) branch 0..4 or −1.
    pub branch: Vec<i64>,
    /// (n) global frame index (keys the embeddings).
    pub index: Vec<i64>,
}

/// The branch a command trains: follow lane 0, left 1, right 2, straight 3;
/// REACH_GOAL none (the original gives those frames no control loss).
pub fn branch_of(c: Command) -> i64 {
    match c {
        Command::ReachGoal => -1,
        other => other.code() as i64 - 2,
    }
}

impl Batch {
    /// An empty batch for frames of `shape`.
    pub fn with_capacity(n: usize, shape: (i64, i64), needs: Needs) -> Self {
        let px = (shape.0 * shape.1) as usize;
        Self {
            n: 0,
            shape,
            seg: Vec::with_capacity(if needs.seg { n * px } else { 0 }),
            rgb: Vec::with_capacity(if needs.rgb { n * px * 3 } else { 0 }),
            ..Default::default()
        }
    }

    /// Appends one decoded frame with global index `index`.
    pub fn push(&mut self, f: &Frame, index: usize, needs: Needs) {
        self.n += 1;
        if needs.seg {
            self.seg.extend_from_slice(&f.seg);
        }
        if needs.rgb {
            self.rgb.extend_from_slice(&f.rgb);
        }
        self.speed.push(f.speed as f32);
        self.intentions
            .extend(f.intentions.to_array().map(|x| x as f32));
        self.controls
            .extend([f.expert.steer, f.expert.throttle, f.expert.brake].map(|x| x as f32));
        self.branch.push(branch_of(f.command));
        self.index.push(index as i64);
    }

    /// The network inputs and loss targets on `device`.
    pub fn to_device(&self, device: Device) -> (Input, Targets) {
        let n = self.n as i64;
        let (h, w) = self.shape;
        let seg = (!self.seg.is_empty()).then(|| {
            Tensor::from_slice(&self.seg)
                .view([n, h, w])
                .to_device(device)
        });
        let rgb = (!self.rgb.is_empty()).then(|| {
            Tensor::from_slice(&self.rgb)
                .view([n, h, w, 3])
                .to_device(device)
                .permute([0, 3, 1, 2])
                .contiguous()
        });
        let speed = Tensor::from_slice(&self.speed).to_device(device);
        let input = Input {
            seg,
            rgb,
            speed: speed.shallow_clone(),
            intentions: Some(
                Tensor::from_slice(&self.intentions)
                    .view([n, 3])
                    .to_device(device),
            ),
        };
        let targets = Targets {
            controls: Tensor::from_slice(&self.controls)
                .view([n, 3])
                .to_device(device),
            branch: Tensor::from_slice(&self.branch).to_device(device),
            speed,
        };
        (input, targets)
    }

    /// The global indices as a tensor.
    pub fn index_tensor(&self) -> Tensor {
        Tensor::from_slice(&self.index).to_kind(Kind::Int64)
    }
}
