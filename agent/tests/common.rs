//! Helpers shared by the agent's tests.
#![allow(dead_code)]

use agent::model::{Arch, Backbone, Depth, ModelConfig};
use agent::train::{NetKind, Profile, TrainConfig};

/// The smallest backbone: ResNet18 at width 1/8 (8-16-32-64 channels).
pub fn tiny() -> Backbone {
    Backbone {
        depth: Depth::ResNet18,
        width: 0.125,
    }
}

/// A tiny network of `arch`.
pub fn tiny_model(arch: Arch) -> ModelConfig {
    ModelConfig {
        arch,
        backbone: tiny(),
        intentions: Default::default(),
    }
}

/// A training config for tests: tiny backbone, small batch, frequent
/// logging and checkpoints.
pub fn tiny_config(net: NetKind, batch: usize, steps: u64) -> TrainConfig {
    TrainConfig {
        backbone: tiny(),
        batch,
        max_steps: steps,
        val_every: 1_000_000,
        checkpoint_every: 1_000_000,
        log_every: 5,
        lr: 1e-3,
        hours: None,
        ..TrainConfig::profile(Profile::Cpu, net)
    }
}

/// Runs libtorch on one thread: results are then bit-for-bit repeatable
/// and the two test threads do not oversubscribe the cores.
pub fn one_thread() {
    tch::set_num_threads(1);
}

/// The training losses a run logged, in step order.
pub fn train_losses(run: &std::path::Path) -> Vec<f64> {
    use agent::train::{RunDir, metrics};
    metrics::read(&RunDir(run.to_path_buf()).metrics())
        .unwrap()
        .iter()
        .filter_map(|r| match r {
            metrics::Record::Train { loss, .. } => Some(*loss),
            _ => None,
        })
        .collect()
}
