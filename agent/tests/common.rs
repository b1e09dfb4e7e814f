//! Helpers shared by the agent's tests.
#![allow(dead_code)]

use agent::model::{Arch, Backbone, Depth, ModelConfig};
use agent::train::{NetKind, Profile, TrainConfig};

/// The smallest backbone: ResNet18 at width 1/8 (8-16-32-64 channels).
pub fn tiny() -> Backbone {
    Backbone {
        depth: Depth::ResNet18,
        width: 0.125,
        zero_residual: false,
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

/// A small synthetic dataset (2 episodes of 40 frames) in `dir`.
pub fn synthetic(dir: &std::path::Path) -> agent::data::Dataset {
    agent::data::synthetic::write(dir, 2, 40, 7).unwrap();
    agent::data::Dataset::open(dir, None).unwrap()
}

/// Training on the CPU, quietly, to the config's step bound.
pub fn quiet() -> agent::train::Options {
    agent::train::Options {
        device: tch::Device::Cpu,
        progress: false,
        stop_after: None,
    }
}

/// Σ |gradient| over the trainable variables named `prefix…` (0 where a
/// variable got none).
pub fn grad_norm(m: &agent::model::Model, prefix: &str) -> f64 {
    m.vs.variables()
        .iter()
        .filter(|(k, t)| k.starts_with(prefix) && t.requires_grad())
        .map(|(_, t)| {
            let g = t.grad();
            if g.defined() {
                g.abs().sum(tch::Kind::Float).double_value(&[])
            } else {
                0.0
            }
        })
        .sum()
}

/// The auxiliary (mimic or side-task) term of each logged training record.
pub fn logged_aux(run: &std::path::Path) -> Vec<f64> {
    use agent::train::{RunDir, metrics};
    metrics::read(&RunDir(run.to_path_buf()).metrics())
        .unwrap()
        .iter()
        .filter_map(|r| match r {
            metrics::Record::Train { mimic, .. } => Some(*mimic),
            _ => None,
        })
        .collect()
}

/// Drives `frames` frames of a Town01 route (spawn 105 to 29, no traffic,
/// weather 1) with `policy` from its camera, checking each control is in
/// range; `look` sees every frame's observation and command first.
pub fn drive_town01(
    policy: &mut agent::policy::Policy,
    frames: usize,
    mut look: impl FnMut(usize, &agent::policy::Policy, &sim::driver::Observation, sim::Command),
) {
    use sim::driver::Driver;
    let town = std::sync::Arc::new(sim::Town::load(sim::assets::town_path("Town01")).unwrap());
    let weather =
        sim::weather::Weather::load_id(&sim::assets::data_root().join("weathers"), 1).unwrap();
    let mut renderer = sim::render::Renderer::new().unwrap();
    let scene = renderer.prepare(&town).unwrap();
    let scenario = sim::world::Scenario {
        town,
        weather: 1,
        vehicles: 0,
        pedestrians: 0,
        seed: 0,
        ego: Some(105),
    };
    let mut ep = sim::episode::Episode::new(scenario, 29).unwrap();
    policy.reset(ep.info());
    assert!(policy.needs_camera());
    for k in 0..frames {
        let cam = renderer.render(&scene, ep.world(), &weather).unwrap();
        let control = {
            let obs = ep.observe(Some(&cam));
            look(k, policy, &obs, ep.command());
            policy.act(&obs, ep.command())
        };
        assert!(control.steer.abs() <= 1.0 && (0.0..=1.0).contains(&control.throttle));
        ep.step(control);
    }
}
