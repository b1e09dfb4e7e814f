//! A tiny squeeze network learns on frames the real collector wrote, and
//! then drives through `sim::driver::Driver`.

mod common;

use agent::data::Dataset;
use agent::policy::{Policy, post_process};
use agent::train::{self, NetKind, Options, Pick};
use common::{one_thread, tiny_config};
use sim::collect::{CollectConfig, Split, collect};
use sim::driver::Driver;
use std::sync::Arc;

use sim::Town;
use sim::episode::Episode;
use sim::render::Renderer;
use sim::weather::Weather;
use sim::world::Scenario;
use tch::Device;

#[test]
fn a_tiny_squeeze_network_learns_on_collected_frames_and_drives() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("train");
    let cfg = CollectConfig {
        hours: 0.04,
        vehicles: (10, 10),
        pedestrians: (10, 10),
        episode_seconds: (60.0, 80.0),
        ..CollectConfig::paper(Split::Train)
    };
    collect(&cfg, &data, 2, &|_, _| {}).unwrap();
    let ds = Dataset::open(&data, None).unwrap();
    assert!(ds.len() >= 1400, "{}", ds.len());

    let mut tc = tiny_config(NetKind::Squeeze, 16, 160);
    tc.log_every = 20;
    let run = tmp.path().join("squeeze");
    let opts = Options {
        device: Device::Cpu,
        progress: false,
        stop_after: None,
    };
    train::train(&tc, &ds, None, None, &run, &opts).unwrap();
    let losses = common::train_losses(&run);
    assert_eq!(losses.len(), 8);
    let first = losses[0];
    let last = (losses[6] + losses[7]) / 2.0;
    assert!(last < 0.7 * first, "loss did not fall enough: {losses:?}");

    // The trained network drives a few frames in the simulator, from the
    // ground-truth segmentation and the intentions.
    let mut policy = Policy::load(&run, Device::Cpu, Pick::Stale).unwrap();
    let town = Arc::new(Town::load(sim::assets::town_path("Town01")).unwrap());
    let weather = Weather::load_id(&sim::assets::data_root().join("weathers"), 1).unwrap();
    let mut renderer = Renderer::new().unwrap();
    let scene = renderer.prepare(&town).unwrap();
    let scenario = Scenario {
        town,
        weather: 1,
        vehicles: 5,
        pedestrians: 5,
        seed: 3,
        ego: Some(10),
    };
    let mut ep = Episode::new(scenario, 40).unwrap();
    policy.reset(ep.info());
    let mut moved = 0.0;
    for _ in 0..30 {
        let cam = renderer.render(&scene, ep.world(), &weather).unwrap();
        let command = ep.command();
        let c = policy.act(&ep.observe(Some(&cam)), command);
        assert!(
            c.steer.abs() <= 1.0
                && (0.0..=1.0).contains(&c.throttle)
                && (0.0..=1.0).contains(&c.brake)
        );
        moved += c.throttle;
        ep.step(c);
    }
    assert!(moved > 0.0, "the learned driver never pressed the throttle");
}

#[test]
fn post_processing_as_the_original() {
    let c = post_process(0.1, 0.5, 0.04);
    assert_eq!((c.throttle, c.brake), (0.5, 0.0));
    let c = post_process(0.1, 0.5, 0.3);
    assert_eq!(c.brake, 0.0, "no braking while the throttle is larger");
    let c = post_process(0.1, 0.2, 0.6);
    assert_eq!((c.throttle, c.brake), (0.2, 0.6));
    let c = post_process(2.0, -0.5, 0.0);
    assert_eq!((c.steer, c.throttle), (1.0, 0.0));
}
