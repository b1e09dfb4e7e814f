//! The numeric formats a run can train in. The optimizer decides from it
//! whether passes run in a bfloat16 copy, so it lives here, below the
//! training loop that picks it.

use serde::{Deserialize, Serialize};

/// Numeric format of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Precision {
    /// 32-bit floats (the reference).
    #[default]
    Fp32,
    /// Weights, activations, gradients and Adam's moments in bfloat16
    /// (AMX / AVX-512 BF16 on CPUs that have them).
    Bf16,
    /// Forward and backward passes in bfloat16, batch norm and the weights
    /// Adam updates in fp32 (what PyTorch's CPU autocast does); the saved
    /// network is fp32.
    Mixed,
}

impl Precision {
    /// The fastest format that trains as accurately as fp32 (README,
    /// "Speed"): mixed precision on CPUs with bfloat16 hardware (AMX or
    /// AVX-512-BF16), fp32 elsewhere — without that hardware oneDNN has no
    /// fast bfloat16 kernels, and a mixed step was 7× *slower* than fp32 on
    /// an AVX2-only AMD EPYC (3.3 s against 0.47 s, squeeze, one thread) —
    /// and fp32 on CUDA, where mixed precision has not been measured.
    pub fn auto(device: tch::Device) -> Self {
        if device == tch::Device::Cpu && machine::Machine::this().has_fast_bf16() {
            Precision::Mixed
        } else {
            Precision::Fp32
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuda_trains_in_fp32() {
        assert_eq!(Precision::auto(tch::Device::Cuda(0)), Precision::Fp32);
    }
}
