//! The original's losses (`sam-driving` `network/loss.py`, `coil_core/train.py`).

use tch::{Device, Kind, Tensor};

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

/// The squeeze network's embeddings of frames (`P*`, `M*`, `I*`), row by
/// row: of a whole dataset as [`crate::embed`] caches them, or of one
/// batch as the mimic loss's targets.
#[derive(Debug)]
pub struct Embeddings {
    /// (N, 512) perception.
    pub p: Tensor,
    /// (N, 128) speed.
    pub m: Tensor,
    /// (N, 128) intentions.
    pub i: Tensor,
}

impl Embeddings {
    /// Rows (frames) held.
    pub fn len(&self) -> usize {
        self.p.size()[0] as usize
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The rows of `index` (e.g. a batch's global frame indices) on
    /// `device`.
    pub fn select(&self, index: &Tensor, device: Device) -> Embeddings {
        let pick = |t: &Tensor| t.index_select(0, index).to_device(device);
        Embeddings {
            p: pick(&self.p),
            m: pick(&self.m),
            i: pick(&self.i),
        }
    }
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

/// One batch's validation terms, as sums over its frames (so batches of
/// any size add up to exact means).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ValSums {
    /// Σ over the frames of each branch (follow, left, right, straight)
    /// of the mean |Δ| over steer, throttle and brake (unweighted, the
    /// original's validation L1).
    pub per_branch: [f64; 4],
    /// Frames per branch.
    pub frames_per_branch: [u64; 4],
    /// Σ over frames of `(‖P−P*‖² + ‖M−M*‖² + ‖I−I*‖²) / 3` (0 without
    /// targets).
    pub mimic: f64,
    /// Frames in all.
    pub frames: u64,
}

impl ValSums {
    /// Adds another batch.
    pub fn add(&mut self, o: &ValSums) {
        self.mimic += o.mimic;
        self.frames += o.frames;
        for k in 0..4 {
            self.per_branch[k] += o.per_branch[k];
            self.frames_per_branch[k] += o.frames_per_branch[k];
        }
    }

    /// The original's validation score: the mean unweighted control L1
    /// over frames with a command branch, plus `0.067 ·` the mean
    /// equal-weighted mimic term.
    pub fn score(&self) -> f64 {
        self.control_mean() + MIMIC_WEIGHT * self.mimic / self.frames.max(1) as f64
    }

    /// The control L1 part alone.
    pub fn control_mean(&self) -> f64 {
        let n: u64 = self.frames_per_branch.iter().sum();
        self.per_branch.iter().sum::<f64>() / n.max(1) as f64
    }

    /// Mean control L1 per branch (`None` for a branch without frames).
    pub fn per_branch_mean(&self) -> [Option<f64>; 4] {
        std::array::from_fn(|k| {
            let n = self.frames_per_branch[k];
            (n > 0).then(|| self.per_branch[k] / n as f64)
        })
    }
}

/// The validation terms of one batch (`coil_core/validate.py`): unlike the
/// training loss, no variable, branch or embedding weights.
pub fn validation(out: &Output, t: &Targets, mimic: Option<&Embeddings>) -> ValSums {
    let k = out.branches.size()[1];
    let mask = branch_mask(&t.branch, k).to_kind(Kind::Float);
    let diff = (&out.branches.to_kind(Kind::Float) - t.controls.to_kind(Kind::Float).unsqueeze(1))
        .abs()
        .mean_dim(-1, false, Kind::Float);
    let per: Vec<f64> = Vec::try_from(
        (diff * &mask)
            .sum_dim_intlist(0, false, Kind::Float)
            .to_kind(Kind::Double),
    )
    .expect("doubles");
    let counts: Vec<f64> = Vec::try_from(
        mask.sum_dim_intlist(0, false, Kind::Float)
            .to_kind(Kind::Double),
    )
    .expect("doubles");
    let mut s = ValSums {
        frames: out.branches.size()[0] as u64,
        ..Default::default()
    };
    for b in 0..(k as usize).min(4) {
        s.per_branch[b] = per[b];
        s.frames_per_branch[b] = counts[b].round() as u64;
    }
    if let Some(e) = mimic {
        let sq = |a: &Tensor, b: &Tensor| {
            (a.to_kind(Kind::Float) - b.to_kind(Kind::Float))
                .square()
                .sum(Kind::Float)
                .double_value(&[])
        };
        s.mimic = (sq(&out.p, &e.p) + sq(&out.m, &e.m) + sq(&out.i, &e.i)) / 3.0;
    }
    s
}
