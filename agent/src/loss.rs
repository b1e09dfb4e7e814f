//! The original's losses (`sam-driving` `network/loss.py`, `coil_core/train.py`).

use tch::{Kind, Tensor};

use crate::model::{Output, SPEED_FACTOR};

/// Weights of steer, throttle and brake in the control L1.
pub const VARIABLE_WEIGHT: [f64; 3] = [0.5, 0.45, 0.05];
/// Weight of the four command branches.
pub const BRANCH_WEIGHT: f64 = 0.95;
/// Weight of the speed-prediction branch.
pub const SPEED_WEIGHT: f64 = 0.05;
/// Overall weight of the mimic loss.
pub const MIMIC_WEIGHT: f64 = 0.067;
/// Weights of the perception, speed and intentions embeddings in it.
pub const MIMIC_PARTS: [f64; 3] = [0.43, 0.14, 0.43];

/// Targets of one batch.
#[derive(Debug)]
pub struct Targets {
    /// (N, 3) expert steer, throttle, brake.
    pub controls: Tensor,
    /// (N) branch index 0..4, or −1 for REACH_GOAL frames (no control loss).
    pub branch: Tensor,
    /// (N) speed, m/s.
    pub speed: Tensor,
}

/// The squeeze network's embeddings of the same frames, the mimic targets.
#[derive(Debug)]
pub struct Embeddings {
    /// (N, 512) perception.
    pub p: Tensor,
    /// (N, 128) speed.
    pub m: Tensor,
    /// (N, 128) intentions.
    pub i: Tensor,
}

/// The loss and its parts (scalars, for logging).
#[derive(Debug)]
pub struct Loss {
    /// What is minimised.
    pub total: Tensor,
    /// Control part.
    pub control: f64,
    /// Speed-prediction part.
    pub speed: f64,
    /// Mimic part (0 without targets).
    pub mimic: f64,
}

/// Per-branch masked L1 on the controls.
///
/// `(1/N) Σ_n Σ_k mask_nk · 0.95 · (0.5|Δsteer| + 0.45|Δthrottle| + 0.05|Δbrake|)`,
/// with `mask_nk` 1 only for the branch of the frame's command.
pub fn control_loss(out: &Output, t: &Targets) -> Tensor {
    let n = out.branches.size()[0];
    let opts = (Kind::Float, out.branches.device());
    let w = Tensor::from_slice(&VARIABLE_WEIGHT.map(|x| x as f32)).to_device(opts.1);
    let diff = (&out.branches - t.controls.to_kind(Kind::Float).unsqueeze(1)).abs() * w;
    let mask = branch_mask(&t.branch, out.branches.size()[1]).to_kind(opts.0);
    (diff.sum_dim_intlist(-1, false, Kind::Float) * mask).sum(Kind::Float)
        * (BRANCH_WEIGHT / n as f64)
}

/// (N) branch indices (−1 for none) → (N, k) one-hot rows.
pub fn branch_mask(branch: &Tensor, k: i64) -> Tensor {
    let b = branch.to_kind(Kind::Int64);
    let valid = b.ge(0);
    let hot = b.clamp(0, k - 1).one_hot(k);
    hot * valid.unsqueeze(1).to_kind(Kind::Int64)
}

/// Speed-prediction L1, with the original's quirk of dividing by the batch
/// size twice: `(1/N) Σ (0.05 |v̂ − v/12|) / N`.
pub fn speed_loss(out: &Output, t: &Targets) -> Tensor {
    let n = out.speed.size()[0] as f64;
    let target = t.speed.to_kind(Kind::Float) / SPEED_FACTOR;
    (&out.speed - target).abs().sum(Kind::Float) * (SPEED_WEIGHT / (n * n))
}

/// `0.067 (0.43 ‖P−P*‖² + 0.14 ‖M−M*‖² + 0.43 ‖I−I*‖²)`, each squared norm
/// summed over the embedding and averaged over the batch.
pub fn mimic_loss(out: &Output, e: &Embeddings) -> Tensor {
    let sq = |a: &Tensor, b: &Tensor| {
        (a - b)
            .square()
            .sum_dim_intlist(1, false, Kind::Float)
            .mean(Kind::Float)
    };
    let [wp, wm, wi] = MIMIC_PARTS;
    (sq(&out.p, &e.p) * wp + sq(&out.m, &e.m) * wm + sq(&out.i, &e.i) * wi) * MIMIC_WEIGHT
}

/// The whole loss: control + speed (+ mimic when targets are given).
pub fn loss(out: &Output, t: &Targets, mimic: Option<&Embeddings>) -> Loss {
    let control = control_loss(out, t);
    let speed = speed_loss(out, t);
    let mut total = &control + &speed;
    let mut mimic_v = 0.0;
    if let Some(e) = mimic {
        let m = mimic_loss(out, e);
        mimic_v = m.double_value(&[]);
        total += m;
    }
    Loss {
        control: control.double_value(&[]),
        speed: speed.double_value(&[]),
        mimic: mimic_v,
        total,
    }
}
