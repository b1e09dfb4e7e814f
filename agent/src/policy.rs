//! A trained network as a driver: the squeeze network drives from the
//! ground-truth segmentation and the rule-computed intentions, the mimic
//! network (and SAM-NM) from the camera's RGB alone.

use std::path::Path;

use sim::Command;
use sim::driver::{Driver, EpisodeInfo, Observation};
use sim::world::Control;
use tch::{Device, Kind, Tensor};

use crate::Error;
use crate::data::branch_of;
use crate::model::{Arch, Input, Model};
use crate::train::{RunDir, TrainConfig};

/// A network driving.
#[derive(Debug)]
pub struct Policy {
    model: Model,
    config: TrainConfig,
    device: Device,
}

impl Policy {
    /// Loads the run in `dir` (its best weights).
    pub fn load(dir: &Path, device: Device) -> Result<Self, Error> {
        let (config, model, _) = RunDir(dir.to_path_buf()).load_model(device)?;
        Ok(Self {
            model,
            config,
            device,
        })
    }

    /// Loads the run in `dir` for driving: on the first GPU when there is
    /// one, else on the CPU with `threads` libtorch threads (benchmark
    /// workers run one policy each, so one thread per worker).
    pub fn load_for_driving(dir: &Path, threads: i32) -> Result<Self, Error> {
        tch::set_num_threads(threads);
        Self::load(dir, Device::cuda_if_available())
    }

    /// Wraps a model already in memory.
    pub fn from_model(model: Model, config: TrainConfig, device: Device) -> Self {
        Self {
            model,
            config,
            device,
        }
    }

    /// The settings the network was trained with.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// The raw network output for one observation: the command's branch
    /// (REACH_GOAL drives with the follow-lane branch).
    fn predict(&self, obs: &Observation, command: Command) -> [f64; 3] {
        let cam = obs
            .camera
            .expect("a learned driver needs the camera (run with rendering on)");
        let (h, w) = (cam.height as i64, cam.width as i64);
        let speed = Tensor::from_slice(&[obs.speed as f32]).to_device(self.device);
        let input = match self.model.net.config().arch {
            Arch::Squeeze => Input {
                seg: Some(
                    Tensor::from_slice(&cam.seg)
                        .view([1, h, w])
                        .to_device(self.device),
                ),
                rgb: None,
                speed,
                intentions: Some(
                    Tensor::from_slice(&obs.intentions.to_array().map(|x| x as f32))
                        .view([1, 3])
                        .to_device(self.device),
                ),
            },
            Arch::Mimic => Input {
                seg: None,
                rgb: Some(
                    Tensor::from_slice(&cam.rgb)
                        .view([1, h, w, 3])
                        .permute([0, 3, 1, 2])
                        .to_device(self.device),
                ),
                speed,
                intentions: None,
            },
        };
        let branch = branch_of(command).max(0);
        let out = tch::no_grad(|| self.model.net.forward_t(&input, false));
        let v: Vec<f32> = Vec::try_from(
            out.branches
                .get(0)
                .get(branch)
                .to_kind(Kind::Float)
                .to_device(Device::Cpu),
        )
        .expect("three floats");
        [v[0] as f64, v[1] as f64, v[2] as f64]
    }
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
