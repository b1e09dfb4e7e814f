//! A trained network as a driver: the squeeze network drives from the
//! ground-truth segmentation and the rule-computed intentions, the mimic
//! network (and SAM-NM) from the camera's RGB alone.

use std::path::Path;

use sim::Command;
use sim::driver::{BatchDriver, Driver, EpisodeInfo, Observation};
use sim::render::CameraImage;
use sim::world::Control;
use tch::{Device, Kind, Tensor};

use crate::Error;
use crate::data::branch_of;
use crate::estimate::Estimator;
use crate::model::{Arch, Input, Model};
use crate::train::{Pick, RunDir, TrainConfig};

/// A network driving.
#[derive(Debug)]
pub struct Policy {
    model: Model,
    config: TrainConfig,
    device: Device,
    /// The two-stage methods' perception network: when set, the (squeeze)
    /// model drives from its estimates of the segmentation and the stop
    /// intentions from RGB instead of the true ones.
    perception: Option<Estimator>,
}

impl Policy {
    /// Loads the run in `dir` at the checkpoint `pick` names.
    pub fn load(dir: &Path, device: Device, pick: Pick) -> Result<Self, Error> {
        let (config, model, _) = RunDir(dir.to_path_buf()).load_model(device, pick)?;
        // A squeeze network trained on a perception network's estimates
        // (two-stage-F, efficient seg) drives from them too.
        let perception = crate::train::perception_of(&config, device)?;
        let mut policy = Self::from_model(model, config, device);
        policy.perception = perception;
        Ok(policy)
    }

    /// Loads the run in `dir` for driving: on the first GPU when there is
    /// one, else on the CPU with `threads` libtorch threads (benchmark
    /// workers run one policy each, so one thread per worker).
    pub fn load_for_driving(dir: &Path, pick: Pick, threads: i32) -> Result<Self, Error> {
        tch::set_num_threads(threads);
        Self::load(dir, Device::cuda_if_available(), pick)
    }

    /// An untrained network of `config`'s shape on the CPU, its weights
    /// drawn from `seed`: a driver that does something arbitrary but is a
    /// fixed function of what it sees (what the benchmark's lockstep tests
    /// compare), and a floor for any trained one.
    pub fn untrained(config: TrainConfig, seed: u64) -> Self {
        let model = Model::new(config.model(), Device::Cpu, seed);
        Self::from_model(model, config, Device::Cpu)
    }

    /// Drives in bfloat16 from now on: about twice the frames per second
    /// on CPUs with AMX or AVX-512-BF16, at the price of the network
    /// computing in 8 bits of mantissa (its controls move by about 1 % of
    /// their range; the README gives the measured effect on the
    /// benchmarks).
    pub fn into_bf16(mut self) -> Self {
        // Folded from the fp32 weights first, then the rest converted.
        self.model.net.fold(Kind::BFloat16);
        self.model.vs.bfloat16();
        self
    }

    /// Wraps a model already in memory, its batch norms folded into its
    /// convolutions for driving (the model is not to be trained after).
    pub fn from_model(mut model: Model, config: TrainConfig, device: Device) -> Self {
        let kind = model.net.head_kind();
        model.net.fold(kind);
        Self {
            model,
            config,
            device,
            perception: None,
        }
    }

    /// [`Policy::two_stage`] for driving, as [`Policy::load_for_driving`].
    pub fn two_stage_for_driving(
        perception: &Path,
        squeeze: &Path,
        pick: Pick,
        threads: i32,
    ) -> Result<Self, Error> {
        tch::set_num_threads(threads);
        Self::two_stage(perception, squeeze, Device::cuda_if_available(), pick)
    }

    /// Two-stage (the paper's baseline): the perception run in `perception`
    /// estimates the segmentation and the stop intentions from the camera's
    /// RGB, and the squeeze run in `squeeze` drives from those estimates.
    pub fn two_stage(
        perception: &Path,
        squeeze: &Path,
        device: Device,
        pick: Pick,
    ) -> Result<Self, Error> {
        let mut policy = Self::load(squeeze, device, pick)?;
        if policy.model.net.config().arch != Arch::Squeeze || policy.perception.is_some() {
            return Err(crate::CheckpointError::NotTwoStage {
                perception: perception.to_path_buf(),
                squeeze: squeeze.to_path_buf(),
            }
            .into());
        }
        policy.perception =
            Some(RunDir(perception.to_path_buf()).load_estimator(pick, false, device)?);
        Ok(policy)
    }

    /// The settings the network was trained with.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// The raw network output for one observation: the command's branch
    /// (REACH_GOAL drives with the follow-lane branch).
    fn predict(&self, obs: &Observation, command: Command) -> [f64; 3] {
        self.predict_batch(&[(obs, command)])[0]
    }

    /// The raw outputs for a batch of observations, one network call.
    ///
    /// # Panics
    /// When an observation has no camera frame: a learned driver needs one.
    pub fn predict_batch(&self, frames: &[(&Observation, Command)]) -> Vec<[f64; 3]> {
        let cams: Vec<&CameraImage> = frames
            .iter()
            .map(|(obs, _)| {
                obs.camera
                    .expect("a learned driver needs the camera (run with rendering on)")
            })
            .collect();
        let Some(first) = cams.first() else {
            return Vec::new();
        };
        let (n, h, w) = (frames.len() as i64, first.height as i64, first.width as i64);
        let speeds: Vec<f32> = frames.iter().map(|(o, _)| o.speed as f32).collect();
        let speed = Tensor::from_slice(&speeds).to_device(self.device);
        let input = match self.model.net.config().arch {
            Arch::Squeeze if self.perception.is_some() => {
                self.estimated_input(&cams, (n, h, w), speed)
            }
            Arch::Squeeze => {
                let seg = cams
                    .iter()
                    .map(|c| c.seg.as_slice())
                    .collect::<Vec<_>>()
                    .concat();
                let ints: Vec<f32> = frames
                    .iter()
                    .flat_map(|(o, _)| o.intentions.to_array().map(|x| x as f32))
                    .collect();
                Input {
                    seg: Some(
                        Tensor::from_slice(&seg)
                            .view([n, h, w])
                            .to_device(self.device),
                    ),
                    rgb: None,
                    speed,
                    intentions: Some(
                        Tensor::from_slice(&ints)
                            .view([n, 3])
                            .to_device(self.device),
                    ),
                }
            }
            Arch::Mimic | Arch::Single | Arch::ResNm | Arch::MultiTask => Input {
                seg: None,
                rgb: Some(rgb_of(&cams, (n, h, w), self.device)),
                speed,
                intentions: None,
            },
        };
        let out = tch::no_grad(|| self.model.net.forward_t(&input, false));
        let branch: Vec<i64> = frames.iter().map(|(_, c)| branch_of(*c)).collect();
        out.controls(&branch)
    }

    /// The squeeze network's input as the perception network estimates it
    /// from the cameras' RGB ([`Estimator::replace`]).
    fn estimated_input(
        &self,
        cams: &[&CameraImage],
        (n, h, w): (i64, i64, i64),
        speed: Tensor,
    ) -> Input {
        let perception = self.perception.as_ref().expect("a two-stage policy");
        let mut input = Input {
            seg: None,
            rgb: Some(rgb_of(cams, (n, h, w), self.device)),
            speed,
            intentions: None,
        };
        perception.replace(&mut input);
        input.rgb = None;
        input
    }
}

/// The cameras' RGB as one (N, 3, H, W) u8 tensor on `device`, channels
/// last in memory as the camera writes it: the convolutions run in that
/// layout without a copy.
fn rgb_of(cams: &[&CameraImage], (n, h, w): (i64, i64, i64), device: Device) -> Tensor {
    let rgb = cams
        .iter()
        .map(|c| c.rgb.as_slice())
        .collect::<Vec<_>>()
        .concat();
    Tensor::from_slice(&rgb)
        .view([n, h, w, 3])
        .permute([0, 3, 1, 2])
        .to_device(device)
}

/// The original's test-time post-processing: a brake below 0.05 is no
/// brake, and no braking while the throttle is larger.
pub fn post_process(steer: f64, throttle: f64, brake: f64) -> Control {
    let mut brake = if brake < 0.05 { 0.0 } else { brake };
    if throttle > brake {
        brake = 0.0;
    }
    Control {
        steer,
        throttle,
        brake,
    }
    .clamped()
}

impl Driver for Policy {
    fn reset(&mut self, _episode: &EpisodeInfo) {}

    fn act(&mut self, obs: &Observation, command: Command) -> Control {
        let [s, t, b] = self.predict(obs, command);
        post_process(s, t, b)
    }

    fn needs_camera(&self) -> bool {
        true
    }
}

/// A [`Policy`] driving every slot of a lockstep batch with one network
/// call per frame. The network keeps no state between frames, so slots
/// need nothing at an episode's start. Whether a row's output depends on
/// the other rows of its batch is up to libtorch's kernels (the README
/// gives the measured difference); a run's batches depend only on its
/// plan, so the same command gives the same results.
impl BatchDriver for Policy {
    fn reset(&mut self, _slot: usize, _episode: &EpisodeInfo) {}

    /// Runs the network on the slots that have a frame only, in slot
    /// order (an empty slot costs nothing; the batch shrinks as a run's
    /// last episodes finish).
    fn act_batch(&mut self, frames: &[Option<(Observation, Command)>]) -> Vec<Control> {
        let live: Vec<(&Observation, Command)> = frames
            .iter()
            .filter_map(|f| f.as_ref().map(|(o, c)| (o, *c)))
            .collect();
        let mut out = self.predict_batch(&live).into_iter();
        frames
            .iter()
            .map(|f| match f {
                Some(_) => {
                    let [s, t, b] = out.next().expect("one output per frame");
                    post_process(s, t, b)
                }
                None => Control::default(),
            })
            .collect()
    }

    fn needs_camera(&self) -> bool {
        true
    }
}
