//! SAM's networks: the squeeze network (segmentation + intentions + speed)
//! and the mimic network (RGB + speed), which share the [`head::Head`].
//!
//! Inputs enter as the dataset stores them (u8 labels, u8 RGB, m/s) and
//! are scaled here, once, the way the original does (one-hot labels,
//! RGB / 255, speed / 12), so training and driving cannot disagree.

pub mod decoder;
pub mod head;
pub mod intention_set;
pub mod resnet;

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn};

pub use decoder::SideOutputs;
pub use intention_set::IntentionSet;
pub use resnet::{Backbone, Depth, ResNet};

use head::{EMBED, Head, Mlp2, PERCEPTION};

/// Segmentation classes (`sim::render::class`), the one-hot depth.
pub const CLASSES: i64 = 6;
/// The original's speed scale: inputs and targets are m/s / 12.
pub const SPEED_FACTOR: f64 = 12.0;

/// Which inputs the network sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Arch {
    /// Segmentation, stop intentions and speed: the privileged teacher.
    Squeeze,
    /// RGB and speed, two ResNets (perception and intentions): the mimic
    /// network and the SAM-NM baseline share it.
    Mimic,
    /// RGB and speed, one ResNet and no intentions embedding: CILRS
    /// (Codevilla et al., 2019), the paper's main comparable baseline.
    Single,
    /// RGB and speed, one (deeper) ResNet whose 640-vector is split into
    /// the perception (512) and intentions (128) embeddings the mimic
    /// network's head takes: Res101-NM, the single-ResNet no-mimicking
    /// baseline with about the parameters of SAM's two ResNets.
    ResNm,
    /// The mimic architecture with decoders on its two embeddings that
    /// estimate the segmentation and the stop intentions: the paper's
    /// multi-task baseline (side tasks learnt alongside driving instead of
    /// mimicked). The decoders run in training only; it drives as the
    /// mimic network does.
    MultiTask,
}

impl Arch {
    /// Whether it drives from the camera's RGB (not the segmentation).
    pub fn sees_rgb(self) -> bool {
        self != Arch::Squeeze
    }

    /// Whether it learns the side tasks (and so trains on segmentation
    /// labels as well as RGB).
    pub fn estimates_side_tasks(self) -> bool {
        self == Arch::MultiTask
    }
}

/// Everything that fixes a network's shape.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Inputs.
    pub arch: Arch,
    /// Backbone depth and width.
    pub backbone: Backbone,
    /// The stop intentions a squeeze network is given (all three unless an
    /// ablation says otherwise; other architectures take none).
    #[serde(default)]
    pub intentions: IntentionSet,
}

/// One batch of network inputs, as stored: labels (N, 88, 200) u8, RGB
/// (N, 3, 88, 200) u8, speed (N) m/s, intentions (N, 3) in [0, 1], order
/// [traffic light, vehicle, pedestrian].
#[derive(Debug)]
pub struct Input {
    /// Segmentation labels; the squeeze network's input.
    pub seg: Option<Tensor>,
    /// Camera RGB, channels first; the mimic network's input.
    pub rgb: Option<Tensor>,
    /// Forward speed, m/s.
    pub speed: Tensor,
    /// Rule-computed stop intentions; the squeeze network's input.
    pub intentions: Option<Tensor>,
}

/// What the network computes.
#[derive(Debug)]
pub struct Output {
    /// (N, 4, 3): steer, throttle, brake for each command branch.
    pub branches: Tensor,
    /// (N): predicted speed / 12.
    pub speed: Tensor,
    /// (N, 512) perception embedding `P` (linear).
    pub p: Tensor,
    /// (N, 128) speed embedding `M` (post-ReLU).
    pub m: Tensor,
    /// (N, 128) intentions embedding `I` (post-ReLU for the squeeze
    /// network, the second ResNet's linear output for the mimic network;
    /// (N, 0) for CILRS, which has none).
    pub i: Tensor,
    /// The multi-task network's side-task estimates (training passes and
    /// [`Network::estimate`] only).
    pub side: Option<SideOutputs>,
}

impl Output {
    /// Row `k`'s steer, throttle and brake from branch `branch[k]`, on the
    /// CPU; a negative branch (REACH_GOAL) reads the follow-lane branch, as
    /// the driver does.
    pub fn controls(&self, branch: &[i64]) -> Vec<[f64; 3]> {
        let v: Vec<f32> = Vec::try_from(
            self.branches
                .to_kind(Kind::Float)
                .to_device(Device::Cpu)
                .contiguous()
                .view([-1]),
        )
        .expect("floats");
        branch
            .iter()
            .enumerate()
            .map(|(k, &b)| {
                let o = (k * 4 + b.max(0) as usize) * 3;
                [v[o] as f64, v[o + 1] as f64, v[o + 2] as f64]
            })
            .collect()
    }
}

// Built once per model; the size difference between variants is harmless.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Perception {
    Squeeze {
        seg: ResNet,
        intentions: Mlp2,
        kept: IntentionSet,
    },
    Mimic {
        perception: ResNet,
        intentions: ResNet,
    },
    Single {
        perception: ResNet,
    },
    ResNm {
        rgb: ResNet,
    },
}

/// A squeeze or mimic network.
#[derive(Debug)]
pub struct Network {
    config: ModelConfig,
    perception: Perception,
    head: Head,
    decoders: Option<decoder::Decoders>,
}

impl Network {
    /// A freshly initialised network with its variables under `p`.
    pub fn new(p: nn::Path, config: ModelConfig) -> Self {
        let bb = &config.backbone;
        let perception = match config.arch {
            Arch::Squeeze => Perception::Squeeze {
                seg: ResNet::new(&p / "seg", bb, CLASSES, PERCEPTION),
                intentions: Mlp2::new(&p / "intentions", config.intentions.width()),
                kept: config.intentions,
            },
            Arch::Mimic | Arch::MultiTask => Perception::Mimic {
                perception: ResNet::new(&p / "rgb_perception", bb, 3, PERCEPTION),
                intentions: ResNet::new(&p / "rgb_intentions", bb, 3, EMBED),
            },
            Arch::Single => Perception::Single {
                perception: ResNet::new(&p / "rgb_perception", bb, 3, PERCEPTION),
            },
            Arch::ResNm => Perception::ResNm {
                rgb: ResNet::new(&p / "rgb", bb, 3, PERCEPTION + EMBED),
            },
        };
        let intentions = if config.arch == Arch::Single {
            0
        } else {
            EMBED
        };
        let head = Head::new(&p / "head", intentions);
        let decoders = config
            .arch
            .estimates_side_tasks()
            .then(|| decoder::Decoders::new(&p, bb));
        Self {
            config,
            perception,
            head,
            decoders,
        }
    }

    /// The shape this network was built with.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The numeric type of the weights (inputs are converted to it).
    pub fn head_kind(&self) -> Kind {
        self.head.speed_in.kind()
    }

    /// Folds every backbone's batch norms into its convolutions, stored as
    /// `kind` (see [`ResNet::fold`]): the driving form of a trained
    /// network. Eval-mode passes use it from then on.
    pub fn fold(&mut self, kind: Kind) {
        match &mut self.perception {
            Perception::Squeeze { seg, .. } => seg.fold(kind),
            Perception::Mimic {
                perception,
                intentions,
            } => {
                perception.fold(kind);
                intentions.fold(kind);
            }
            Perception::Single { perception } => perception.fold(kind),
            Perception::ResNm { rgb } => rgb.fold(kind),
        }
    }

    /// Runs the network; `train` enables dropout and batch statistics.
    ///
    /// # Panics
    /// When an input the architecture needs is missing.
    pub fn forward_t(&self, input: &Input, train: bool) -> Output {
        self.run(input, train, None, train).0
    }

    /// An eval-mode pass through the unfolded weights with the side-task
    /// decoders run (their estimates in [`Output::side`]; `None` for a
    /// network without decoders): how well the multi-task network learnt
    /// the side tasks (`crate::quality`).
    pub fn estimate(&self, input: &Input) -> Output {
        self.run(input, false, None, true).0
    }

    /// An eval-mode pass that also returns each backbone's output of
    /// `layer` (1–4), named ("seg"; "perception", "intentions"; "rgb"), for
    /// Grad-CAM (`crate::saliency`): the unfolded weights, in the graph.
    /// A layer the backbones do not have gives no maps.
    ///
    /// # Panics
    /// When an input the architecture needs is missing.
    pub fn forward_capture(
        &self,
        input: &Input,
        layer: usize,
    ) -> (Output, Vec<(&'static str, Tensor)>) {
        self.run(input, false, Some(layer), false)
    }

    /// The pass behind [`Network::forward_t`] and
    /// [`Network::forward_capture`].
    fn run(
        &self,
        input: &Input,
        train: bool,
        capture: Option<usize>,
        side: bool,
    ) -> (Output, Vec<(&'static str, Tensor)>) {
        let decode = self.decoders.as_ref().filter(|_| side && capture.is_none());
        let mut maps = Vec::new();
        let mut backbone = |name: &'static str, net: &ResNet, x: &Tensor| match capture {
            None => net.forward_t(x, train),
            Some(layer) => {
                let (out, kept) = net.forward_capture(x, layer);
                maps.extend(kept.map(|t| (name, t)));
                out
            }
        };
        // Inputs take the weights' kind, so a bf16-converted model runs too.
        let kind = self.head_kind();
        let speed = (input.speed.to_kind(kind) / SPEED_FACTOR).unsqueeze(1);
        let mut skips = Vec::new();
        let (p, i) = match &self.perception {
            Perception::Squeeze {
                seg,
                intentions,
                kept,
            } => {
                let labels = input.seg.as_ref().expect("the squeeze network needs seg");
                let ints = input
                    .intentions
                    .as_ref()
                    .expect("the squeeze network needs intentions");
                let p = backbone("seg", seg, &one_hot(labels).to_kind(kind));
                (p, intentions.forward(&kept.select(ints).to_kind(kind)))
            }
            Perception::Mimic {
                perception,
                intentions,
            } => {
                let rgb = input.rgb.as_ref().expect("the mimic network needs rgb");
                let x = rgb.to_kind(kind) / 255.0;
                let p = if decode.is_some() {
                    let (p, maps) = perception.forward_skips(&x, train);
                    skips = maps;
                    p
                } else {
                    backbone("perception", perception, &x)
                };
                (p, backbone("intentions", intentions, &x))
            }
            Perception::Single { perception } => {
                let rgb = input.rgb.as_ref().expect("CILRS needs rgb");
                let x = rgb.to_kind(kind) / 255.0;
                let p = backbone("perception", perception, &x);
                let none = Tensor::zeros([p.size()[0], 0], (kind, p.device()));
                (p, none)
            }
            Perception::ResNm { rgb: net } => {
                let rgb = input.rgb.as_ref().expect("Res-NM needs rgb");
                let x = rgb.to_kind(kind) / 255.0;
                let both = backbone("rgb", net, &x);
                (
                    both.narrow(1, 0, PERCEPTION),
                    both.narrow(1, PERCEPTION, EMBED),
                )
            }
        };
        let h = self.head.forward_t(&p, &i, &speed, train);
        let side = decode.map(|d| {
            let frame = input.rgb.as_ref().map_or((88, 200), |r| {
                let s = r.size();
                (s[2], s[3])
            });
            SideOutputs {
                seg: d.seg.forward_t(&p, &skips, frame, train),
                intentions: d.intentions.forward(&i),
            }
        });
        let out = Output {
            branches: h.branches,
            speed: h.speed,
            p,
            m: h.m,
            i,
            side,
        };
        (out, maps)
    }
}

/// Labels (N, H, W) → one-hot (N, 6, H, W) float, built channels-first
/// directly (a comparison against 0..6) rather than through `one_hot`'s
/// int64 (N, H, W, 6) and a permuting copy.
pub fn one_hot(labels: &Tensor) -> Tensor {
    let classes = Tensor::arange(CLASSES, (Kind::Uint8, labels.device())).view([1, CLASSES, 1, 1]);
    labels
        .to_kind(Kind::Uint8)
        .unsqueeze(1)
        .eq_tensor(&classes)
        .to_kind(Kind::Float)
}

/// A network together with its variables.
#[derive(Debug)]
pub struct Model {
    /// The variables (what checkpoints hold).
    pub vs: nn::VarStore,
    /// The network.
    pub net: Network,
}

impl Model {
    /// A freshly initialised model on `device`; the init is drawn from
    /// libtorch's generator seeded with `seed`.
    pub fn new(config: ModelConfig, device: Device, seed: u64) -> Self {
        tch::manual_seed(seed as i64);
        let vs = nn::VarStore::new(device);
        let net = Network::new(vs.root(), config);
        Self { vs, net }
    }

    /// Loads backbone weights from a local file of named tensors (for
    /// example ImageNet weights converted from torchvision with
    /// `{k: v for k, v in resnet34().state_dict().items()}` saved by
    /// `torch.save` of a dict, or any tch `.ot` / `.safetensors` file) into
    /// every ResNet of the network, matching torchvision's names
    /// (`conv1.weight`, `layer1.0.bn1.running_mean`, …).
    ///
    /// As the original, the fc is never loaded; a `conv1` whose input
    /// channels differ (the squeeze network's 6) is skipped. Returns how
    /// many tensors were copied.
    pub fn load_backbone(&mut self, path: &std::path::Path) -> Result<usize, crate::Error> {
        let named =
            crate::archive::load(path).map_err(|e| crate::CheckpointError::UnreadableWeights {
                path: path.to_path_buf(),
                reason: e,
            })?;
        let prefixes = ["seg.", "rgb_perception.", "rgb_intentions.", "rgb."];
        let mut vars = self.vs.variables();
        let mut copied = 0;
        for (name, src) in &named {
            if name.starts_with("fc.") {
                continue;
            }
            for pre in prefixes {
                if let Some(dst) = vars.get_mut(&format!("{pre}{name}"))
                    && dst.size() == src.size()
                {
                    tch::no_grad(|| dst.copy_(src));
                    copied += 1;
                }
            }
        }
        if copied == 0 {
            return Err(crate::CheckpointError::NoBackboneMatch {
                path: path.to_path_buf(),
            }
            .into());
        }
        Ok(copied)
    }

    /// Number of trainable scalars.
    pub fn parameters(&self) -> i64 {
        self.vs
            .trainable_variables()
            .iter()
            .map(|t| t.numel() as i64)
            .sum()
    }
}
