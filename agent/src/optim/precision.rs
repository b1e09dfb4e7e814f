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
