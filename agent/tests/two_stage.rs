//! The perception network (segmentation and stop intentions from RGB, no
//! driving), the two-stage driver (the squeeze network driving from its
//! estimates) and feature mimic (a mimic network imitating its
//! embeddings), on tiny networks.

mod common;

use std::path::Path;

use agent::embed;
use agent::loss::{MimicTerm, MimicWeights};
use agent::model::{Arch, Input, Model};
use agent::policy::Policy;
use agent::train::{self, MimicTargets, NetKind, Pick, RunDir, TrainConfig, metrics};
use common::{one_thread, tiny_config};
use tch::{Device, Kind, Tensor};

fn records(run: &Path) -> Vec<metrics::Record> {
    metrics::read(&RunDir(run.to_path_buf()).metrics()).unwrap()
}

#[test]
fn perception_two_stage_and_feature_mimic() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = common::synthetic(&tmp.path().join("data"));
    let val = common::synthetic(&tmp.path().join("val"));

    // The perception network learns the side tasks only: its side loss
    // falls, no control loss is logged, its driving head never moves, and
    // its validation score is the side loss.
    let perception = tmp.path().join("perception");
    let cfg = TrainConfig {
        log_every: 10,
        val_every: 30,
        ..tiny_config(NetKind::Perception, 8, 60)
    };
    train::train(&cfg, &ds, Some(&val), None, &perception, &common::quiet()).unwrap();
    let recs = records(&perception);
    let side: Vec<(f64, f64)> = recs
        .iter()
        .filter_map(|r| match r {
            metrics::Record::Train { mimic, control, .. } => Some((*mimic, *control)),
            _ => None,
        })
        .collect();
    assert!(side.iter().all(|&(_, c)| c == 0.0), "{side:?}");
    assert!(
        side[5].0 < 0.8 * side[0].0,
        "side loss did not fall: {side:?}"
    );
    let vals: Vec<f64> = recs
        .iter()
        .filter_map(|r| match r {
            metrics::Record::Val { loss, .. } => Some(*loss),
            _ => None,
        })
        .collect();
    assert_eq!(vals.len(), 2);
    assert!(vals.iter().all(|v| v.is_finite() && *v > 0.0), "{vals:?}");
    let (_, trained, _) = RunDir(perception.clone())
        .load_model(Device::Cpu, Pick::Last)
        .unwrap();
    let fresh = Model::new(cfg.model(), Device::Cpu, cfg.seed);
    let w = |m: &Model, k: &str| m.vs.variables()[k].shallow_clone();
    assert!(w(&trained, "head.branch.0.2.weight").equal(&w(&fresh, "head.branch.0.2.weight")));
    assert!(!w(&trained, "seg_decoder.out.weight").equal(&w(&fresh, "seg_decoder.out.weight")));

    // Feature mimic: the perception network's embeddings are a mimic
    // network's targets (RGB in, P and I out), with the p and i terms.
    let e = embed::cached(&perception, Pick::Stale, &ds, Device::Cpu, false).unwrap();
    assert_eq!(e.p.size(), [ds.len() as i64, 512]);
    assert_eq!(e.i.size(), [ds.len() as i64, 128]);
    let targets = MimicTargets {
        train: e,
        val: None,
    };
    let fm = tmp.path().join("feature-mimic");
    let cfg = TrainConfig {
        mimic_weights: MimicWeights::default().only(&[MimicTerm::P, MimicTerm::I]),
        log_every: 2,
        ..tiny_config(NetKind::Mimic, 4, 4)
    };
    train::train(&cfg, &ds, None, Some(&targets), &fm, &common::quiet()).unwrap();
    assert!(records(&fm).iter().any(|r| matches!(r,
        metrics::Record::Train { mimic, .. } if *mimic > 0.0)));

    // Two-stage: the squeeze network drives from the perception
    // network's estimates, exactly as the two networks chained by hand.
    let squeeze = tmp.path().join("squeeze");
    train::train(
        &tiny_config(NetKind::Squeeze, 4, 4),
        &ds,
        None,
        None,
        &squeeze,
        &common::quiet(),
    )
    .unwrap();
    let e = Policy::two_stage(&squeeze, &perception, Device::Cpu, Pick::Last).unwrap_err();
    assert!(e.to_string().contains("perception run"), "{e}");
    let mut policy = Policy::two_stage(&perception, &squeeze, Device::Cpu, Pick::Last).unwrap();
    let (_, sq, _) = RunDir(squeeze.clone())
        .load_model(Device::Cpu, Pick::Last)
        .unwrap();

    common::drive_town01(&mut policy, 10, |frame, policy, obs, command| {
        if frame == 0 {
            let got = policy.predict_batch(&[(obs, command)])[0];
            let cam = obs.camera.unwrap();
            let rgb = Tensor::from_slice(&cam.rgb)
                .view([1, cam.height as i64, cam.width as i64, 3])
                .permute([0, 3, 1, 2]);
            let speed = Tensor::from_slice(&[obs.speed as f32]);
            let seen = Input {
                seg: None,
                rgb: Some(rgb),
                speed: speed.shallow_clone(),
                intentions: None,
            };
            let side = tch::no_grad(|| trained.net.estimate(&seen)).side.unwrap();
            let by_hand = Input {
                seg: Some(side.labels()),
                rgb: None,
                speed,
                intentions: Some(side.intentions.clamp(0.0, 1.0)),
            };
            let out = tch::no_grad(|| sq.net.forward_t(&by_hand, false));
            let b = agent::data::branch_of(command).max(0);
            let want: Vec<f32> =
                Vec::try_from(out.branches.get(0).get(b).to_kind(Kind::Float)).unwrap();
            for k in 0..3 {
                assert!(
                    (got[k] - want[k] as f64).abs() < 1e-4,
                    "{got:?} vs {want:?}"
                );
            }
        }
    });
    assert_eq!(trained.net.config().arch, Arch::MultiTask);

    // Two-stage-F: the squeeze network fine-tuned on the estimates, from
    // its weights on the true inputs; efficient seg: trained from scratch
    // on coarsened estimates. Both drive from their perception network.
    let f = tmp.path().join("two-stage-f");
    let cfg = TrainConfig {
        perception: Some(perception.clone()),
        init: Some(squeeze.clone()),
        ..tiny_config(NetKind::Squeeze, 4, 3)
    };
    train::train(&cfg, &ds, None, None, &f, &common::quiet()).unwrap();
    let policy = Policy::load(&f, Device::Cpu, Pick::Last).unwrap();
    assert_eq!(
        policy.config().perception.as_deref(),
        Some(perception.as_path())
    );
    // It started from the squeeze run: after 3 small steps its weights
    // are near those, far from a fresh init's.
    let (_, tuned, _) = RunDir(f.clone())
        .load_model(Device::Cpu, Pick::Last)
        .unwrap();
    let dist = |a: &Model, b: &Model| {
        let k = "head.branch.0.2.weight";
        (w(a, k) - w(b, k)).abs().sum(Kind::Float).double_value(&[])
    };
    let fresh_sq = Model::new(cfg.model(), Device::Cpu, 99);
    assert!(dist(&tuned, &sq) < 0.5 * dist(&fresh_sq, &sq));
    let coarse = tmp.path().join("efficient-seg");
    let cfg = TrainConfig {
        perception: Some(perception.clone()),
        coarse: true,
        ..tiny_config(NetKind::Squeeze, 4, 3)
    };
    train::train(&cfg, &ds, None, None, &coarse, &common::quiet()).unwrap();
    assert!(
        Policy::load(&coarse, Device::Cpu, Pick::Last)
            .unwrap()
            .config()
            .coarse
    );
    // Coarse masks without a perception run, or estimates for a mimic
    // network, are refused.
    let bad = TrainConfig {
        coarse: true,
        ..tiny_config(NetKind::Squeeze, 4, 3)
    };
    assert_eq!(bad.check().unwrap_err().0, "coarse");
    let bad = TrainConfig {
        perception: Some(perception.clone()),
        ..tiny_config(NetKind::SamNm, 4, 3)
    };
    assert_eq!(bad.check().unwrap_err().0, "perception");
}
