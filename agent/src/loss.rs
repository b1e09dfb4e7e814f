//! The original's losses (`sam-driving` `network/loss.py`, `coil_core/train.py`).

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use crate::model::{Output, SPEED_FACTOR, SideOutputs};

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

/// The mimic loss's weights of the perception, speed and intentions
/// terms, as the parts of the original's overall [`MIMIC_WEIGHT`]: the
/// paper's λ' of a term is `0.067 × part` (0.0288, 0.0094, 0.0288 by
/// default, the paper's "0.03"). Stored as parts so that the default loss
/// is computed exactly as the original's formula, bit for bit with runs
/// trained before the weights could be changed; a zero part switches a
/// term off (the original's `USE_*_REP_LOSS` switches, and the paper's
/// only-segmentation / only-intentions ablation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MimicWeights {
    /// Perception part (λ'₁ / 0.067).
    pub p: f64,
    /// Speed part.
    pub m: f64,
    /// Intentions part (λ'₂ / 0.067).
    pub i: f64,
}

impl Default for MimicWeights {
    fn default() -> Self {
        let [p, m, i] = MIMIC_PARTS;
        Self { p, m, i }
    }
}

/// A term of the mimic loss, as `--mimic-terms` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MimicTerm {
    /// The perception (segmentation) embedding `P`.
    P,
    /// The speed embedding `M`.
    M,
    /// The intentions embedding `I`.
    I,
}

impl MimicWeights {
    /// The effective weights λ' (what the paper quotes), in P, M, I order.
    pub fn lambdas(&self) -> [f64; 3] {
        [self.p, self.m, self.i].map(|w| w * MIMIC_WEIGHT)
    }

    /// These weights with every term not in `terms` switched off.
    pub fn only(self, terms: &[MimicTerm]) -> Self {
        let on = |t| if terms.contains(&t) { 1.0 } else { 0.0 };
        Self {
            p: self.p * on(MimicTerm::P),
            m: self.m * on(MimicTerm::M),
            i: self.i * on(MimicTerm::I),
        }
    }

    /// These weights with the λ' values of `spec` — `p=0.0144,i=0.0576`,
    /// any of p, m and i, effective weights as the paper quotes them —
    /// replacing their terms' defaults.
    pub fn with_lambdas(mut self, spec: &str) -> Result<Self, String> {
        for part in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let Some((key, value)) = part.split_once('=') else {
                return Err(format!("'{part}': expected TERM=WEIGHT, e.g. p=0.0144"));
            };
            let v: f64 = value
                .trim()
                .parse()
                .map_err(|_| format!("'{part}': '{value}' is not a number"))?;
            if !(v.is_finite() && (0.0..=10.0).contains(&v)) {
                return Err(format!("'{part}': a weight must be in [0, 10]"));
            }
            let slot = match key.trim() {
                "p" => &mut self.p,
                "m" => &mut self.m,
                "i" => &mut self.i,
                other => return Err(format!("'{other}': the terms are p, m and i")),
            };
            *slot = v / MIMIC_WEIGHT;
        }
        Ok(self)
    }

    /// The first weight out of its bounds.
    pub fn check(&self) -> Result<(), String> {
        for (name, w) in [("p", self.p), ("m", self.m), ("i", self.i)] {
            if !(w.is_finite() && (0.0..=1000.0).contains(&w)) {
                return Err(format!("{name} must be in [0, 1000], found {w}"));
            }
        }
        Ok(())
    }

    /// Whether a term counts (its weight is not zero), P, M, I.
    fn on(&self) -> [bool; 3] {
        [self.p, self.m, self.i].map(|w| w != 0.0)
    }
}

/// The mimic term of one training batch: the squeeze network's embeddings
/// of its frames, the weights, and which frames carry side-task
/// annotations (`--mimic-hours`; all of them when `None`).
#[derive(Debug)]
pub struct MimicBatch<'a> {
    /// The targets, row by row as the batch's frames.
    pub targets: &'a Embeddings,
    /// The terms' weights.
    pub weights: MimicWeights,
    /// (N) 1 for a frame whose annotations the loss may use, 0 for one it
    /// must not (`None`: every frame is annotated).
    pub annotated: Option<Tensor>,
}

/// Weight of the multi-task network's segmentation term (cross-entropy,
/// mean over pixels). Ours: the paper gives no value.
pub const SEG_WEIGHT: f64 = 0.1;
/// Weight of the multi-task network's intentions term (L1, mean over the
/// three). Ours, as [`SEG_WEIGHT`].
pub const INTENTION_WEIGHT: f64 = 0.1;

/// The multi-task network's side-task loss: `0.1 · CE(seg, labels) + 0.1 ·
/// mean |Î − I|` against the true segmentation labels (N, H, W) and stop
/// intentions (N, 3).
pub fn side_task_loss(side: &SideOutputs, labels: &Tensor, intentions: &Tensor) -> Tensor {
    let ce = side.seg.to_kind(Kind::Float).cross_entropy_loss(
        &labels.to_kind(Kind::Int64),
        None::<Tensor>,
        tch::Reduction::Mean,
        -100,
        0.0,
    );
    let l1 = (side.intentions.to_kind(Kind::Float) - intentions.to_kind(Kind::Float))
        .abs()
        .mean(Kind::Float);
    ce * SEG_WEIGHT + l1 * INTENTION_WEIGHT
}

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
    /// (N, 4, 3) the squeeze network's raw steer, throttle and brake for
    /// every command branch: the control mimic's targets. Every set
    /// `crate::embed` computes or reads has them (an older cache without
    /// them is recomputed); `None` only for embeddings made by hand.
    pub c: Option<Tensor>,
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
            c: self.c.as_ref().map(pick),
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
    /// Auxiliary part: the mimic term, or the multi-task network's
    /// side-task term (0 for the others).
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

/// The control mimic's loss (LBC's whiteboxing): every branch of every
/// frame learns the squeeze network's controls for that command,
/// `(1/N) Σ_n Σ_k 0.95 · (0.5|Δsteer| + 0.45|Δthrottle| + 0.05|Δbrake|)`
/// against `teacher` (N, 4, 3) — the original's control loss with the
/// branch mask all ones, so each branch learns from every frame where it
/// learnt from a quarter of them (REACH_GOAL frames included: the teacher
/// has an answer for every command there too).
pub fn whitebox_loss(out: &Output, teacher: &Tensor) -> Tensor {
    let n = out.branches.size()[0];
    let device = out.branches.device();
    let w = Tensor::from_slice(&VARIABLE_WEIGHT.map(|x| x as f32)).to_device(device);
    ((&out.branches - teacher.to_kind(Kind::Float)).abs() * w).sum(Kind::Float)
        * (BRANCH_WEIGHT / n as f64)
}

/// The control mimic's whole loss: [`whitebox_loss`] against the squeeze
/// network's controls + the speed-prediction loss (no expert label, no
/// embedding term).
pub fn loss_whitebox(out: &Output, t: &Targets, teacher: &Tensor) -> Loss {
    let control = whitebox_loss(out, teacher);
    let speed = speed_loss(out, t);
    Loss {
        control: control.double_value(&[]),
        speed: speed.double_value(&[]),
        mimic: 0.0,
        total: &control + &speed,
    }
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
    weighted_mimic_loss(out, e, &MimicWeights::default(), None)
}

/// `0.067 (w_p ‖P−P*‖² + w_m ‖M−M*‖² + w_i ‖I−I*‖²)`, each squared norm
/// summed over the embedding and averaged over the batch's annotated
/// frames (`annotated`, (N) of 0/1; all frames when `None`; 0 when none
/// is). A term of weight 0 is left out of the graph, so it gives its
/// embedding's layers no gradient at all.
///
/// Averaging over the annotated frames, not the whole batch, is our
/// choice (the paper does not say): the weight λ' keeps its meaning per
/// annotated frame when fewer hours are annotated.
pub fn weighted_mimic_loss(
    out: &Output,
    e: &Embeddings,
    w: &MimicWeights,
    annotated: Option<&Tensor>,
) -> Tensor {
    let sq = |a: &Tensor, b: &Tensor| {
        let rows = (a - b).square().sum_dim_intlist(1, false, Kind::Float);
        match annotated {
            None => rows.mean(Kind::Float),
            Some(mask) => (rows * mask).sum(Kind::Float) / mask.sum(Kind::Float).clamp_min(1.0),
        }
    };
    let terms = [
        (&out.p, &e.p, w.p),
        (&out.m, &e.m, w.m),
        (&out.i, &e.i, w.i),
    ];
    let mut sum: Option<Tensor> = None;
    for (a, b, weight) in terms {
        if weight == 0.0 {
            continue;
        }
        let t = sq(a, b) * weight;
        sum = Some(match sum {
            None => t,
            Some(s) => s + t,
        });
    }
    match sum {
        Some(s) => s * MIMIC_WEIGHT,
        None => Tensor::zeros([], (Kind::Float, out.p.device())),
    }
}

/// The whole loss: control + speed (+ mimic, with the original's weights,
/// when targets are given).
pub fn loss(out: &Output, t: &Targets, mimic: Option<&Embeddings>) -> Loss {
    let batch = mimic.map(|targets| MimicBatch {
        targets,
        weights: MimicWeights::default(),
        annotated: None,
    });
    loss_mimicking(out, t, batch.as_ref())
}

/// The whole loss: control + speed (+ the mimic term of `mimic`).
pub fn loss_mimicking(out: &Output, t: &Targets, mimic: Option<&MimicBatch>) -> Loss {
    let control = control_loss(out, t);
    let speed = speed_loss(out, t);
    let mut total = &control + &speed;
    let mut mimic_v = 0.0;
    if let Some(b) = mimic {
        let m = weighted_mimic_loss(out, b.targets, &b.weights, b.annotated.as_ref());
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
    /// Σ over frames of the side-task loss (the perception network's whole
    /// validation score; 0 for the others).
    pub side: f64,
    /// Frames in all.
    pub frames: u64,
}

impl ValSums {
    /// Adds another batch.
    pub fn add(&mut self, o: &ValSums) {
        self.mimic += o.mimic;
        self.side += o.side;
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
        let n = self.frames.max(1) as f64;
        self.control_mean() + MIMIC_WEIGHT * self.mimic / n + self.side / n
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
/// training loss, no variable, branch or embedding weights — but only the
/// mimic terms `weights` switches on count.
pub fn validation(
    out: &Output,
    t: &Targets,
    mimic: Option<&Embeddings>,
    weights: &MimicWeights,
) -> ValSums {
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
        let [p, m, i] = weights.on().map(|on| if on { 1.0 } else { 0.0 });
        s.mimic = (sq(&out.p, &e.p) * p + sq(&out.m, &e.m) * m + sq(&out.i, &e.i) * i) / 3.0;
    }
    s
}
