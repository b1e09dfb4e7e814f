//! What a training run is: the network, its profile and the constants of
//! the original's schedule.

use serde::{Deserialize, Serialize};

use crate::loss::MimicWeights;
use crate::model::{Arch, Backbone, Depth, IntentionSet, ModelConfig};

pub use crate::optim::Precision;

/// Which of the paper's networks is trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum NetKind {
    /// The squeeze network (privileged inputs).
    Squeeze,
    /// The mimic network: RGB, control loss + mimic loss against the
    /// squeeze network's embeddings.
    Mimic,
    /// The mimic architecture without the mimic loss (SAM-NM).
    SamNm,
    /// CILRS: one ResNet on RGB and speed, the speed-prediction branch, no
    /// side tasks.
    Cilrs,
    /// Control mimic (Table 1's comparable baseline for LBC): the mimic
    /// architecture trained on the squeeze network's *controls* for all
    /// four commands at every frame (LBC's "whiteboxing"), not on its
    /// embeddings.
    ControlMimic,
    /// Res-NM (the paper's Res101-NM): one ResNet on RGB — ResNet101 in the
    /// paper profile, a quarter-width ResNet50 in the CPU profile, each
    /// about as many parameters as the mimic network's two ResNets — with
    /// the mimic network's head, trained without mimicking.
    ResNm,
    /// Multi-task: the mimic architecture with decoders on its embeddings
    /// learning the segmentation and the stop intentions alongside the
    /// controls (the paper's strongest alternative to mimicking).
    MultiTask,
    /// The perception network of the two-stage methods and the teacher of
    /// feature mimic: the multi-task architecture trained on the side tasks
    /// alone (segmentation and stop intentions from RGB; no control loss).
    Perception,
}

impl NetKind {
    /// The architecture it trains.
    pub fn arch(self) -> Arch {
        match self {
            NetKind::Squeeze => Arch::Squeeze,
            NetKind::Mimic | NetKind::SamNm | NetKind::ControlMimic => Arch::Mimic,
            NetKind::Cilrs => Arch::Single,
            NetKind::ResNm => Arch::ResNm,
            NetKind::MultiTask | NetKind::Perception => Arch::MultiTask,
        }
    }

    /// Whether its loss has the mimic term.
    pub fn mimics(self) -> bool {
        self == NetKind::Mimic
    }

    /// Whether it learns to drive (all but the perception network, which
    /// learns only the side tasks).
    pub fn drives(self) -> bool {
        self != NetKind::Perception
    }

    /// Whether it learns from a trained squeeze network's outputs (its
    /// embeddings, or its controls), which `--squeeze` names.
    pub fn learns_from_squeeze(self) -> bool {
        matches!(self, NetKind::Mimic | NetKind::ControlMimic)
    }
}

/// The two sets of settings the README documents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Profile {
    /// The paper's: ResNet34, batch 120, validation every 20k steps.
    Paper,
    /// Sized for a 2-core CPU: a quarter-width ResNet18 and batch 32 on the
    /// paper's 10 hours, with the schedule's step counts scaled down
    /// accordingly.
    Cpu,
}

/// Every setting of a run; saved as `config.ron` in the run directory, and
/// a resumed run must match it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The network trained.
    pub net: NetKind,
    /// Its backbone.
    pub backbone: Backbone,
    /// Frames per step.
    pub batch: usize,
    /// Adam's initial learning rate.
    pub lr: f64,
    /// The learning rate is multiplied by `lr_decay` when the training loss
    /// has not decreased for `lr_patience` steps…
    pub lr_patience: usize,
    /// …tested every `lr_check_every` steps.
    pub lr_check_every: u64,
    /// Decay factor.
    pub lr_decay: f64,
    /// Validation interval, steps.
    pub val_every: u64,
    /// Validation frames (evenly spaced over the validation set; 0 = all).
    pub val_frames: usize,
    /// Training stops when validation has not decreased for this many
    /// rounds.
    pub early_stop_rounds: usize,
    /// Checkpoint interval, steps.
    pub checkpoint_every: u64,
    /// Upper bound on steps.
    pub max_steps: u64,
    /// Logging interval, steps.
    pub log_every: u64,
    /// Hours of training data used (SAM: 10).
    pub hours: Option<f64>,
    /// Seeds the init, the sampling and the dropout.
    pub seed: u64,
    /// Numeric format of weights and activations.
    #[serde(default)]
    pub precision: Precision,
    /// Backbone weights loaded before the first step (ImageNet weights
    /// cannot be downloaded here; the paper's mimic network started from
    /// them, ours starts from scratch unless this is set).
    #[serde(default)]
    pub pretrained: Option<std::path::PathBuf>,
    /// The stop intentions a squeeze network is given (`--intentions`;
    /// all three for SAM).
    #[serde(default, skip_serializing_if = "IntentionSet::is_all")]
    pub intentions: IntentionSet,
    /// The mimic loss's term weights (`--mimic-terms`, `--mimic-weights`;
    /// the original's by default).
    #[serde(default, skip_serializing_if = "is_default_weights")]
    pub mimic_weights: MimicWeights,
    /// Side-task annotations only on the first this many hours of the
    /// training data: the mimic loss sees those frames only, the control
    /// loss all of them (`--mimic-hours`; `None`: every frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mimic_hours: Option<f64>,
    /// Squeeze network only: the perception run whose estimates from RGB
    /// replace the true segmentation and intentions, in training and when
    /// driving (two-stage-F, efficient seg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub perception: Option<std::path::PathBuf>,
    /// With `perception`: its pedestrians, vehicles and traffic signs
    /// coarsened to bounding boxes (efficient seg).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub coarse: bool,
    /// A run of the same network whose weights (its stale point) the first
    /// step starts from (two-stage-F: the squeeze network trained on the
    /// true inputs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<std::path::PathBuf>,
}

fn is_default_weights(w: &MimicWeights) -> bool {
    *w == MimicWeights::default()
}

impl TrainConfig {
    /// The settings of `profile` for `net`.
    pub fn profile(profile: Profile, net: NetKind) -> Self {
        let mut cfg = Self::profile_backbone(profile, net);
        if net == NetKind::ResNm {
            cfg.backbone.depth = match profile {
                Profile::Paper => Depth::ResNet101,
                Profile::Cpu => Depth::ResNet50,
            };
            // Trained from scratch with the original's init, the deep
            // bottleneck network stalls at the loss of a driver that does
            // not turn; each block starting as the identity, it learns
            // (README, "Res-NM"). Pretrained weights overwrite it.
            cfg.backbone.zero_residual = true;
        }
        cfg
    }

    /// The profile's settings with its usual backbone.
    fn profile_backbone(profile: Profile, net: NetKind) -> Self {
        match profile {
            Profile::Paper => Self {
                net,
                backbone: Backbone {
                    depth: Depth::ResNet34,
                    width: 1.0,
                    zero_residual: false,
                },
                batch: 120,
                lr: 2e-4,
                lr_patience: 5000,
                lr_check_every: 1000,
                lr_decay: 0.1,
                val_every: 20_000,
                val_frames: 0,
                early_stop_rounds: 3,
                checkpoint_every: 20_000,
                max_steps: 1_000_000,
                log_every: 100,
                hours: Some(10.0),
                seed: 0,
                precision: Precision::Fp32,
                pretrained: None,
                intentions: IntentionSet::ALL,
                mimic_weights: MimicWeights::default(),
                mimic_hours: None,
                perception: None,
                coarse: false,
                init: None,
            },
            Profile::Cpu => Self {
                net,
                backbone: Backbone {
                    depth: Depth::ResNet18,
                    width: 0.25,
                    zero_residual: false,
                },
                batch: 32,
                lr: 2e-4,
                lr_patience: 1500,
                lr_check_every: 250,
                lr_decay: 0.1,
                // As the paper's: validation 4× as far apart as the
                // learning-rate patience, so early stopping (3 rounds)
                // comes after the learning rate has had room to decay. At
                // 1,000 steps apart it fired at step 12,000 with the
                // learning rate never decayed, on a checkpoint that drove
                // 8 of 40 test episodes where the one 1,000 steps earlier
                // drove 40 (README, "Reproducing SAM").
                val_every: 6000,
                val_frames: 2000,
                early_stop_rounds: 3,
                checkpoint_every: 500,
                max_steps: 60_000,
                log_every: 50,
                // The paper's 10 hours: collecting them takes minutes, and
                // a step costs the same whatever the set's size.
                hours: Some(10.0),
                seed: 0,
                precision: Precision::Fp32,
                pretrained: None,
                intentions: IntentionSet::ALL,
                mimic_weights: MimicWeights::default(),
                mimic_hours: None,
                perception: None,
                coarse: false,
                init: None,
            },
        }
    }

    /// The first setting out of its bounds, with what is wrong. The bounds
    /// are wide but finite: a damaged `config.ron` must not build a network
    /// a million channels wide or ask libtorch for a batch of 10^19 frames.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let w = self.backbone.width;
        if !(w.is_finite() && w > 0.0 && w <= 4.0) {
            return Err(("width", format!("must be in (0, 4], found {w}")));
        }
        if !(1..=4096).contains(&self.batch) {
            return Err((
                "batch",
                format!("must be in 1..=4096, found {}", self.batch),
            ));
        }
        if !(self.lr.is_finite() && self.lr > 0.0 && self.lr <= 1.0) {
            return Err(("lr", format!("must be in (0, 1], found {}", self.lr)));
        }
        if !(self.lr_decay.is_finite() && self.lr_decay > 0.0 && self.lr_decay <= 1.0) {
            return Err((
                "lr_decay",
                format!("must be in (0, 1], found {}", self.lr_decay),
            ));
        }
        for (field, v) in [
            ("lr_check_every", self.lr_check_every),
            ("val_every", self.val_every),
            ("checkpoint_every", self.checkpoint_every),
            ("log_every", self.log_every),
        ] {
            if v == 0 {
                return Err((field, "must be at least 1".into()));
            }
        }
        if let Some(h) = self.hours
            && !(h.is_finite() && h > 0.0 && h <= 1e6)
        {
            return Err(("hours", format!("must be in (0, 1000000], found {h}")));
        }
        self.mimic_weights
            .check()
            .map_err(|why| ("mimic_weights", why))?;
        if let Some(h) = self.mimic_hours
            && !(h.is_finite() && (0.0..=1e6).contains(&h))
        {
            return Err(("mimic_hours", format!("must be in [0, 1000000], found {h}")));
        }
        let mimic_settings =
            self.mimic_hours.is_some() || self.mimic_weights != MimicWeights::default();
        if mimic_settings && !self.net.mimics() {
            let field = if self.mimic_hours.is_some() {
                "mimic_hours"
            } else {
                "mimic_weights"
            };
            return Err((
                field,
                format!(
                    "mimic-loss settings are for the mimic network, not {:?}",
                    self.net
                ),
            ));
        }
        if self.perception.is_some() && self.net != NetKind::Squeeze {
            return Err((
                "perception",
                format!(
                    "estimated inputs are the squeeze network's, not {:?}'s",
                    self.net
                ),
            ));
        }
        if self.coarse && self.perception.is_none() {
            return Err(("coarse", "coarse masks need a perception run".into()));
        }
        if !self.intentions.is_all() && self.net.arch() != Arch::Squeeze {
            return Err((
                "intentions",
                format!(
                    "only the squeeze network takes intentions, not {:?}",
                    self.net
                ),
            ));
        }
        Ok(())
    }

    /// Parses and checks the text of a run's `config.ron`; `path` names
    /// it in errors, with the line (and for a syntax error the column).
    pub fn from_ron(src: &str, path: &std::path::Path) -> Result<Self, crate::Error> {
        let bad = |line, column, reason| crate::CheckpointError::BadConfig {
            path: path.to_path_buf(),
            line,
            column,
            reason,
        };
        let cfg: Self = ron::from_str(src)
            .map_err(|e| bad(e.span.start.line, e.span.start.col, e.code.to_string()))?;
        cfg.check().map_err(|(field, why)| {
            let line = sim::data_error::line_of(src, field).unwrap_or(1);
            bad(line, 1, format!("{field}: {why}"))
        })?;
        Ok(cfg)
    }

    /// The network's shape.
    pub fn model(&self) -> ModelConfig {
        ModelConfig {
            arch: self.net.arch(),
            backbone: self.backbone,
            intentions: self.intentions,
        }
    }

    /// The settings a resumed run must share with the run it resumes (all
    /// but the step bound).
    pub fn same_run(&self, other: &Self) -> bool {
        Self {
            max_steps: 0,
            ..self.clone()
        } == Self {
            max_steps: 0,
            ..other.clone()
        }
    }
}
