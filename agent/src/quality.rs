//! How well a network estimates the side tasks: per-class IoU and mIoU of
//! its segmentation and the mean L1 of its stop intentions on a dataset.
//! The two-stage methods' failures start in their perception, and the
//! multi-task network's decoders show what its embeddings hold.

use tch::{Device, Kind, Tensor};

use crate::data::loader::read_batch;
use crate::data::{Dataset, Needs};
use crate::model::{CLASSES, Model};
use crate::{DataError, Error};

/// The six classes, in label order (the original's mapping).
pub const CLASS_NAMES: [&str; 6] = [
    "other",
    "pedestrian",
    "road boundary",
    "road",
    "vehicle",
    "traffic sign",
];

/// Intersection and union pixel counts per class, summed over frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IouCounts {
    /// Pixels both estimated and labelled as the class.
    pub intersection: [u64; 6],
    /// Pixels estimated or labelled as the class.
    pub union: [u64; 6],
}

impl IouCounts {
    /// Adds a batch of estimated and true labels (same shape, values 0..6).
    pub fn add(&mut self, estimated: &Tensor, truth: &Tensor) {
        let (e, t) = (estimated.to_kind(Kind::Uint8), truth.to_kind(Kind::Uint8));
        for c in 0..CLASSES as usize {
            let (ec, tc) = (e.eq(c as i64), t.eq(c as i64));
            let count = |x: Tensor| x.sum(Kind::Int64).int64_value(&[]) as u64;
            self.intersection[c] += count(ec.logical_and(&tc));
            self.union[c] += count(ec.logical_or(&tc));
        }
    }

    /// IoU per class (`None` for a class neither labelled nor estimated).
    pub fn per_class(&self) -> [Option<f64>; 6] {
        std::array::from_fn(|c| {
            (self.union[c] > 0).then(|| self.intersection[c] as f64 / self.union[c] as f64)
        })
    }

    /// Mean IoU over the classes present.
    pub fn mean(&self) -> f64 {
        let v: Vec<f64> = self.per_class().into_iter().flatten().collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    }
}

/// A network's side-task quality on a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct Quality {
    /// Segmentation counts.
    pub iou: IouCounts,
    /// Mean |Î − I| over frames and the three intentions.
    pub intention_l1: f64,
    /// Frames measured.
    pub frames: usize,
}

impl Quality {
    /// A markdown table: IoU per class, mIoU, intention L1.
    pub fn markdown(&self) -> String {
        let mut s = String::from("| class | IoU |\n|---|---:|\n");
        for (name, v) in CLASS_NAMES.iter().zip(self.iou.per_class()) {
            let v = v.map_or("–".into(), |v| format!("{:.3}", v));
            s += &format!("| {name} | {v} |\n");
        }
        s += &format!("| **mIoU** | **{:.3}** |\n\n", self.iou.mean());
        s += &format!(
            "Stop intentions: mean L1 {:.4} over {} frames.\n",
            self.intention_l1, self.frames
        );
        s
    }
}

/// Measures `model`'s side-task estimates on `frames` frames of `ds`
/// spread evenly over it (all of them for 0), in eval mode.
pub fn measure(
    model: &Model,
    ds: &Dataset,
    frames: usize,
    batch: usize,
    device: Device,
) -> Result<Quality, Error> {
    if !model.net.config().arch.estimates_side_tasks() {
        return Err(DataError::NoSideTasks {
            path: ds.dir.clone(),
        }
        .into());
    }
    let n = if frames == 0 {
        ds.len()
    } else {
        frames.min(ds.len())
    };
    let indices: Vec<usize> = (0..n).map(|k| k * ds.len() / n).collect();
    let needs = Needs {
        seg: true,
        rgb: true,
    };
    let mut readers = ds.readers()?;
    let mut iou = IouCounts::default();
    let mut l1 = 0.0;
    for chunk in indices.chunks(batch.max(1)) {
        let b = read_batch(ds, &mut readers, chunk, needs)?;
        let (input, _) = b.to_device(device);
        let out = tch::no_grad(|| model.net.estimate(&input));
        let side = out.side.expect("a network with decoders estimates");
        let truth = input.seg.as_ref().expect("labels read");
        iou.add(&side.labels(), truth);
        let ints = input.intentions.as_ref().expect("intentions read");
        l1 += (side.intentions.to_kind(Kind::Float) - ints.to_kind(Kind::Float))
            .abs()
            .sum(Kind::Float)
            .double_value(&[]);
    }
    Ok(Quality {
        iou,
        intention_l1: l1 / (n * 3).max(1) as f64,
        frames: n,
    })
}
