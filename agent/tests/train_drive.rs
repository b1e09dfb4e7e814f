//! Training and driving see the same thing: a collected episode is
//! replayed in the simulator with its recorded controls, and at every
//! frame the driving path (`Episode::observe` → `Policy`, as the benchmark
//! drives) and the training path (episode file → loader → network, as the
//! trainer learns) must give a network the same inputs and so the same
//! controls. This rules out a mismatch of steering sign or units, speed
//! normalisation, segmentation classes, the intentions' order, the command
//! → branch mapping and the expert's labels between the two.

mod common;

use std::sync::Arc;

use agent::data::loader::read_batch;
use agent::data::{Dataset, Needs, branch_of};
use agent::model::{Arch, Model};
use agent::policy::Policy;
use agent::train::NetKind;
use common::{one_thread, tiny_config};
use sim::Town;
use sim::collect::{CollectConfig, Split, collect};
use sim::dataset::EpisodeReader;
use sim::driver::Driver;
use sim::episode::Episode;
use sim::expert::Expert;
use sim::render::Renderer;
use sim::weather::Weather;
use sim::world::Scenario;
use tch::{Device, Kind};

/// The training path's controls for global frame `i`, every branch.
fn trained_outputs(
    model: &Model,
    ds: &Dataset,
    readers: &mut [EpisodeReader],
    i: usize,
    needs: Needs,
) -> Vec<[f64; 3]> {
    let b = read_batch(ds, readers, &[i], needs).unwrap();
    let (input, _) = b.to_device(Device::Cpu);
    let out = tch::no_grad(|| model.net.forward_t(&input, false));
    let v: Vec<f32> = Vec::try_from(out.branches.to_kind(Kind::Float).view([-1])).unwrap();
    v.chunks(3)
        .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64])
        .collect()
}

fn max_diff(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max)
}

#[test]
fn a_network_sees_the_same_frame_when_training_and_when_driving() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("train");
    let cfg = CollectConfig {
        hours: 0.004,
        vehicles: (8, 8),
        pedestrians: (8, 8),
        episode_seconds: (20.0, 20.0),
        ..CollectConfig::paper(Split::Train)
    };
    collect(&cfg, &data, 1, &|_, _| {}).unwrap();
    let ds = Dataset::open(&data, None).unwrap();
    let path = &ds.files[0];
    let mut reader = EpisodeReader::open(path).unwrap();
    let meta = reader.meta.clone();

    // The two networks, each twice: as the trainer holds it and as the
    // benchmark drives it (batch norms folded), from the same seed.
    let nets: Vec<(Model, Policy, Needs)> = [NetKind::Squeeze, NetKind::Mimic, NetKind::Cilrs]
        .into_iter()
        .map(|net| {
            let tc = tiny_config(net, 4, 1);
            let model = Model::new(tc.model(), Device::Cpu, 11);
            let needs = Needs {
                seg: tc.net.arch() == Arch::Squeeze,
                rgb: tc.net.arch().sees_rgb(),
            };
            (model, Policy::untrained(tc, 11), needs)
        })
        .collect();

    let town = Arc::new(Town::load(sim::assets::town_path(&meta.town)).unwrap());
    let weather =
        Weather::load_id(&sim::assets::data_root().join("weathers"), meta.weather).unwrap();
    let mut renderer = Renderer::new().unwrap();
    let scene = renderer.prepare(&town).unwrap();
    let scenario = Scenario {
        town,
        weather: meta.weather,
        vehicles: meta.vehicles,
        pedestrians: meta.pedestrians,
        seed: meta.seed,
        ego: Some(meta.start),
    };
    let mut ep = Episode::new(scenario, meta.goals[0]).unwrap();
    let mut readers = ds.readers().unwrap();
    let mut expert = Expert::default();
    expert.reset(ep.info());
    let (mut compared, mut branch_matters, mut speed_matters) = (0, 0, 0);
    for i in 0..reader.len() {
        let f = reader.frame(i).unwrap();
        let cam = renderer.render(&scene, ep.world(), &weather).unwrap();
        let obs = ep.observe(Some(&cam));
        let command = ep.command();
        // What the file holds is what the driver is given (the file keeps
        // numbers as 32-bit floats, which is what the networks take).
        assert_eq!(command, f.command, "frame {i}: command");
        assert_eq!(obs.speed as f32, f.speed as f32, "frame {i}: speed");
        let ints = |x: sim::driver::Intentions| x.to_array().map(|v| v as f32);
        assert_eq!(
            ints(obs.intentions),
            ints(f.intentions),
            "frame {i}: intentions"
        );
        assert!(cam.seg == f.seg, "frame {i}: segmentation");
        assert!(cam.rgb == f.rgb, "frame {i}: RGB");
        // The label is what the expert, as a driver, does here (stored as
        // 32-bit floats).
        let label = expert.act(&obs, command);
        let f32s = |c: sim::world::Control| [c.steer, c.throttle, c.brake].map(|x| x as f32);
        assert_eq!(f32s(label), f32s(f.expert), "frame {i}: expert label");
        for (model, policy, needs) in &nets {
            let drive = policy.predict_batch(&[(&obs, command)])[0];
            let train = trained_outputs(model, &ds, &mut readers, i, *needs);
            let b = branch_of(command).max(0) as usize;
            let d = max_diff(drive, train[b]);
            assert!(
                d < 1e-4,
                "frame {i}, {:?}: driving {drive:?} vs training {:?} (Δ {d:e})",
                model.net.config().arch,
                train[b]
            );
            // The comparison is sharp enough to see a wrong branch or a
            // wrongly scaled speed.
            if (0..4).any(|k| k != b && max_diff(drive, train[k]) > 1e-3) {
                branch_matters += 1;
            }
            let faster = sim::driver::Observation {
                speed: obs.speed * 1.5 + 1.0,
                camera: obs.camera,
                intentions: obs.intentions,
                waypoints: obs.waypoints,
                world: obs.world,
            };
            if max_diff(policy.predict_batch(&[(&faster, command)])[0], drive) > 1e-3 {
                speed_matters += 1;
            }
            compared += 1;
        }
        ep.step(f.applied);
        if ep.at_goal() {
            break;
        }
    }
    assert!(compared >= 2 * 100, "{compared} frames compared");
    assert_eq!(
        branch_matters, compared,
        "every branch gives other controls"
    );
    assert!(
        speed_matters > compared / 2,
        "{speed_matters} of {compared}"
    );
}
