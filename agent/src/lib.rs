//! # agent — SAM's networks, their training and their driving policy
//!
//! The squeeze network learns to drive from privileged inputs (the
//! segmentation and the rule-computed stop intentions); the mimic network
//! learns from the RGB camera alone, driving like the squeeze network and
//! imitating its embeddings. Both run on libtorch through `tch`, on the CPU
//! or, where one exists, a CUDA GPU, with the same code.
//!
//! - [`model`]: ResNet backbones, the squeeze and mimic networks.
//! - [`loss`]: the original's control, speed and mimic losses.
//! - [`data`]: the collector's episodes as training batches.
//! - [`optim`]: Adam over flat parameter and gradient buffers (its state
//!   saved in checkpoints), and mixed precision: bfloat16 passes, fp32
//!   master weights.
//! - [`archive`]: tensor files walked and checksummed before libtorch reads
//!   them; [`checkpoint`]: model + optimizer + progress in one atomic file.
//! - [`train`]: the training loop, its profiles, metrics and plots.
//! - [`embed`]: the squeeze network's embeddings, computed once and cached.
//! - [`error`]: what can go wrong, as types that name the file.
//! - [`policy`]: a trained network as a [`sim::driver::Driver`].
//! - [`probe`]: open-loop go/stop decisions by situation, beside the expert's.
//! - [`saliency`]: Grad-CAM, where a network looks when it decides.
//! - [`ship`]: a trained run reduced to its driving weights under `models/`.
//! - [`speed`]: training-step and inference speed (`agent bench`).

pub mod archive;
pub mod checkpoint;
pub mod data;
pub mod embed;
pub mod error;
pub mod estimate;
pub mod loss;
pub mod model;
pub mod optim;
pub mod policy;
pub mod probe;
pub mod quality;
pub mod saliency;
pub mod ship;
pub mod speed;
pub mod train;

pub use error::{CheckpointError, DataError, Error};

/// The device to train and drive on: `"cpu"`, `"cuda"`, `"cuda:N"` or
/// `"auto"` (the first GPU when there is one).
pub fn device(name: &str) -> Result<tch::Device, String> {
    match name {
        "auto" => Ok(tch::Device::cuda_if_available()),
        "cpu" => Ok(tch::Device::Cpu),
        "cuda" => Ok(tch::Device::Cuda(0)),
        s => s
            .strip_prefix("cuda:")
            .and_then(|n| n.parse().ok())
            .map(tch::Device::Cuda)
            .ok_or_else(|| format!("unknown device '{s}' (cpu, cuda, cuda:N or auto)")),
    }
}
