//! The part the squeeze and mimic networks share: speed encoder, joint
//! layers, the four command branches and the speed-prediction branch.

use tch::nn;
use tch::{Kind, Tensor};

use super::resnet::linear;

/// Width of the perception embedding `P`.
pub const PERCEPTION: i64 = 512;
/// Width of the speed (`M`) and intention (`I`) embeddings.
pub const EMBED: i64 = 128;
/// Width of the joint layer.
pub const JOINT: i64 = 512;
/// Command branches: follow lane, left, right, straight.
pub const BRANCHES: i64 = 4;

/// `FC a → b → c` with ReLU after each layer and no dropout (the
/// original's measurement and intention encoders).
#[derive(Debug)]
pub struct Mlp2 {
    l1: nn::Linear,
    l2: nn::Linear,
}

impl Mlp2 {
    /// Two layers, `cin → EMBED → EMBED`.
    pub fn new(p: nn::Path, cin: i64) -> Self {
        Self {
            l1: linear(&p / "0", cin, EMBED),
            l2: linear(&p / "1", EMBED, EMBED),
        }
    }

    /// The floating-point kind of the weights (f32, or bf16 when converted).
    pub fn kind(&self) -> tch::Kind {
        self.l1.ws.kind()
    }

    /// Post-ReLU output: this is what the mimic network's targets are.
    pub fn forward(&self, xs: &Tensor) -> Tensor {
        xs.apply(&self.l1).relu().apply(&self.l2).relu()
    }
}

/// Dropout whose mask is drawn in fp32 whatever the activations' type,
/// so a mixed-precision run drops the units the fp32 run with the same
/// seed drops (libtorch draws its own dropout's mask in the input's type,
/// and differently per type).
#[derive(Debug, Clone, Copy)]
struct Dropout(f64);

impl nn::ModuleT for Dropout {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        if !train {
            return xs.shallow_clone();
        }
        let keep = Tensor::rand(xs.size(), (Kind::Float, xs.device()))
            .ge(self.0)
            .to_kind(xs.kind());
        xs * keep * (1.0 / (1.0 - self.0))
    }
}

/// One output branch: `512 → 256 → 256 → n`, dropout 0.5 before the second
/// ReLU, linear output.
#[derive(Debug)]
struct Branch {
    l1: nn::Linear,
    l2: nn::Linear,
    out: nn::Linear,
}

impl Branch {
    fn new(p: nn::Path, n: i64) -> Self {
        Self {
            l1: linear(&p / "0", JOINT, 256),
            l2: linear(&p / "1", 256, 256),
            out: linear(&p / "2", 256, n),
        }
    }

    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        xs.apply(&self.l1)
            .relu()
            .apply(&self.l2)
            .apply_t(&Dropout(0.5), train)
            .relu()
            .apply(&self.out)
    }
}

/// Everything after the embeddings.
#[derive(Debug)]
pub struct Head {
    /// Speed encoder, `1 → 128 → 128`.
    pub speed_in: Mlp2,
    joint: nn::Linear,
    joint_speed: nn::Linear,
    branches: Vec<Branch>,
    speed_out: Branch,
}

/// What the head computes.
#[derive(Debug)]
pub struct HeadOut {
    /// Controls per branch, (N, 4, 3): steer, throttle, brake.
    pub branches: Tensor,
    /// Predicted speed / 12, (N).
    pub speed: Tensor,
    /// Speed embedding `M`, (N, 128).
    pub m: Tensor,
}

impl Head {
    /// A freshly initialised head over an intentions embedding of width
    /// `intentions` ([`EMBED`]; 0 for a network without one, CILRS).
    pub fn new(p: nn::Path, intentions: i64) -> Self {
        Self {
            speed_in: Mlp2::new(&p / "speed_in", 1),
            joint: linear(&p / "joint", PERCEPTION + EMBED + intentions, JOINT),
            joint_speed: linear(&p / "joint_speed", PERCEPTION + intentions, JOINT),
            branches: (0..BRANCHES)
                .map(|k| Branch::new(&p / "branch" / k, 3))
                .collect(),
            speed_out: Branch::new(&p / "speed_out", 1),
        }
    }

    /// `p` perception (N, 512), `i` intentions embedding (N, 128, or N, 0
    /// without one), `speed` the scaled speed (N, 1).
    ///
    /// The speed branch sees only perception and intentions, not the speed
    /// input, so it cannot copy it (the original's J2).
    pub fn forward_t(&self, p: &Tensor, i: &Tensor, speed: &Tensor, train: bool) -> HeadOut {
        let m = self.speed_in.forward(speed);
        let j = Tensor::cat(&[p, &m, i], 1).apply(&self.joint).relu();
        let j2 = Tensor::cat(&[p, i], 1).apply(&self.joint_speed).relu();
        let outs: Vec<Tensor> = self
            .branches
            .iter()
            .map(|b| b.forward_t(&j, train))
            .collect();
        HeadOut {
            branches: Tensor::stack(&outs, 1),
            speed: self.speed_out.forward_t(&j2, train).squeeze_dim(1),
            m,
        }
    }
}
