//! Speed of one training step and of batch-1 inference, for the squeeze
//! and mimic networks, in fp32 and bf16. `agent/reference/bench_torch.py`
//! measures the same networks in PyTorch for the README's ratio.

use std::time::Instant;

use serde::Serialize;
use tch::{Device, Kind, Tensor};

use crate::loss::{self, Embeddings, Targets};
use crate::model::{Arch, Input, Model, ModelConfig};
use crate::optim::Optimizer;

pub use crate::optim::Precision;

/// One measurement.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    /// What was timed.
    pub what: String,
    /// Milliseconds per call (median of the timed calls).
    pub ms: f64,
}

/// Random inputs of the right shapes and ranges.
pub fn random_input(arch: Arch, n: i64, device: Device) -> Input {
    let (h, w) = (88, 200);
    let opts = (Kind::Uint8, device);
    match arch {
        Arch::Squeeze => Input {
            seg: Some(Tensor::randint(6, [n, h, w], opts)),
            rgb: None,
            speed: Tensor::rand([n], (Kind::Float, device)) * 10.0,
            intentions: Some(Tensor::rand([n, 3], (Kind::Float, device))),
        },
        Arch::MultiTask => Input {
            seg: Some(Tensor::randint(6, [n, h, w], opts)),
            rgb: Some(Tensor::randint(256, [n, 3, h, w], opts)),
            speed: Tensor::rand([n], (Kind::Float, device)) * 10.0,
            intentions: Some(Tensor::rand([n, 3], (Kind::Float, device))),
        },
        Arch::Mimic | Arch::Single | Arch::ResNm => Input {
            seg: None,
            rgb: Some(Tensor::randint(256, [n, 3, h, w], opts)),
            speed: Tensor::rand([n], (Kind::Float, device)) * 10.0,
            intentions: None,
        },
    }
}

/// Random loss targets for `n` frames.
pub fn random_targets(n: i64, device: Device) -> Targets {
    Targets {
        controls: Tensor::rand([n, 3], (Kind::Float, device)),
        branch: Tensor::randint(4, [n], (Kind::Int64, device)),
        speed: Tensor::rand([n], (Kind::Float, device)) * 10.0,
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn model(config: ModelConfig, device: Device, precision: Precision) -> Model {
    let mut m = Model::new(config, device, 0);
    if precision == Precision::Bf16 {
        m.vs.bfloat16();
    }
    m
}

/// Where a training step's time goes, milliseconds (medians).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StepTime {
    /// Forward pass and loss.
    pub forward: f64,
    /// Backward pass.
    pub backward: f64,
    /// Adam update.
    pub update: f64,
    /// The whole step.
    pub total: f64,
}

/// One forward + backward + Adam step at batch `n`; the mimic network's
/// step includes the mimic loss.
pub fn train_step(
    config: ModelConfig,
    n: i64,
    device: Device,
    precision: Precision,
    iters: usize,
) -> StepTime {
    let m = model(config, device, precision);
    let mut opt = Optimizer::new(&m, 2e-4, precision);
    let input = random_input(config.arch, n, device);
    let targets = random_targets(n, device);
    let kind = if precision == Precision::Bf16 {
        Kind::BFloat16
    } else {
        Kind::Float
    };
    let emb = (config.arch == Arch::Mimic).then(|| Embeddings {
        p: Tensor::rand([n, 512], (kind, device)),
        m: Tensor::rand([n, 128], (kind, device)),
        i: Tensor::rand([n, 128], (kind, device)),
        c: None,
    });
    let sync = || {
        if let Device::Cuda(i) = device {
            tch::Cuda::synchronize(i as i64);
        }
    };
    let (mut fwd, mut bwd, mut upd, mut all) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in 0..iters + 2 {
        let t0 = Instant::now();
        let out = opt.network(&m).forward_t(&input, true);
        let mut l = loss::loss(&out, &targets, emb.as_ref());
        if let (Some(side), Some(labels), Some(ints)) = (&out.side, &input.seg, &input.intentions) {
            l.total = &l.total + loss::side_task_loss(side, labels, ints);
        }
        sync();
        let t1 = Instant::now();
        opt.zero_grad();
        l.total.backward();
        sync();
        let t2 = Instant::now();
        opt.step();
        sync();
        let t3 = Instant::now();
        if k >= 2 {
            let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
            fwd.push(ms(t0, t1));
            bwd.push(ms(t1, t2));
            upd.push(ms(t2, t3));
            all.push(ms(t0, t3));
        }
    }
    StepTime {
        forward: median(fwd),
        backward: median(bwd),
        update: median(upd),
        total: median(all),
    }
}

/// Milliseconds of one forward of `batch` frames in eval mode without
/// gradients, RGB fed channels last as the camera writes it (what driving
/// does). Mixed precision drives in fp32, so it times as fp32.
pub fn inference(
    config: ModelConfig,
    device: Device,
    precision: Precision,
    batch: i64,
    iters: usize,
) -> f64 {
    let precision = if precision == Precision::Mixed {
        Precision::Fp32
    } else {
        precision
    };
    let mut m = model(config, device, precision);
    // The driving form: batch norms folded into the convolutions.
    let kind = m.net.head_kind();
    m.net.fold(kind);
    let mut input = random_input(config.arch, batch, device);
    input.rgb = input
        .rgb
        .map(|t| t.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2]));
    let mut times = Vec::new();
    tch::no_grad(|| {
        for k in 0..iters + 5 {
            let t = Instant::now();
            let out = m.net.forward_t(&input, false);
            let _ = out.branches.to_device(Device::Cpu);
            if k >= 5 {
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
    });
    median(times)
}
