//! The multi-task baseline: decoders on the mimic architecture's two
//! embeddings estimate the segmentation (with skips from the encoder) and
//! the stop intentions; they train with the controls, are measured by IoU,
//! and stay out of the driving pass.

mod common;

use agent::model::{Arch, Model};
use agent::policy::Policy;
use agent::quality::{self, IouCounts};
use agent::speed::random_input;
use agent::train::{self, NetKind, Pick, RunDir};
use common::{one_thread, tiny_config, tiny_model};
use tch::{Device, Tensor};

#[test]
fn iou_by_hand() {
    let est = Tensor::from_slice(&[0u8, 1, 1, 1]).view([1, 2, 2]);
    let truth = Tensor::from_slice(&[0u8, 1, 0, 1]).view([1, 2, 2]);
    let mut c = IouCounts::default();
    c.add(&est, &truth);
    let per = c.per_class();
    assert_eq!(per[0], Some(0.5));
    assert!((per[1].unwrap() - 2.0 / 3.0).abs() < 1e-12);
    assert!(per[2..].iter().all(Option::is_none));
    assert!((c.mean() - (0.5 + 2.0 / 3.0) / 2.0).abs() < 1e-12);
    // A perfect estimate scores 1.
    let mut p = IouCounts::default();
    p.add(&truth, &truth);
    assert_eq!(p.mean(), 1.0);
}

#[test]
fn the_decoders_estimate_full_frames_in_training_and_not_when_driving() {
    one_thread();
    let m = Model::new(tiny_model(Arch::MultiTask), Device::Cpu, 1);
    let input = random_input(Arch::MultiTask, 2, Device::Cpu);
    let train = m.net.forward_t(&input, true);
    let side = train
        .side
        .as_ref()
        .expect("training estimates the side tasks");
    assert_eq!(side.seg.size(), [2, 6, 88, 200]);
    assert_eq!(side.intentions.size(), [2, 3]);
    assert_eq!(side.labels().size(), [2, 88, 200]);
    // The side-task loss reaches the decoders and both ResNets.
    let labels = input.seg.as_ref().unwrap();
    let ints = input.intentions.as_ref().unwrap();
    agent::loss::side_task_loss(side, labels, ints).backward();
    for prefix in [
        "seg_decoder.",
        "intention_decoder.",
        "rgb_perception.layer1.",
        "rgb_intentions.",
    ] {
        assert!(
            common::grad_norm(&m, prefix) > 0.0,
            "no side-task gradient in {prefix}"
        );
    }
    // Driving runs no decoder; `estimate` does, in eval mode.
    let drive = tch::no_grad(|| m.net.forward_t(&input, false));
    assert!(drive.side.is_none());
    let est = tch::no_grad(|| m.net.estimate(&input));
    assert!(drive.branches.allclose(&est.branches, 1e-6, 1e-6, false));
    assert!(est.side.is_some());
}

#[test]
fn multi_task_trains_is_measured_round_trips_and_drives() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = common::synthetic(&tmp.path().join("data"));
    let run = tmp.path().join("multi-task");
    let mut cfg = tiny_config(NetKind::MultiTask, 8, 60);
    cfg.log_every = 10;
    train::train(&cfg, &ds, None, None, &run, &common::quiet()).unwrap();
    let side = common::logged_aux(&run);
    assert_eq!(side.len(), 6);
    assert!(
        side[5] < 0.8 * side[0],
        "the side-task loss did not fall: {side:?}"
    );
    let (loaded, model, _) = RunDir(run.clone())
        .load_model(Device::Cpu, Pick::Last)
        .unwrap();
    assert_eq!(loaded.net, NetKind::MultiTask);
    let q = quality::measure(&model, &ds, 16, 8, Device::Cpu).unwrap();
    assert_eq!(q.frames, 16);
    assert!((0.0..=1.0).contains(&q.iou.mean()));
    assert!(q.markdown().contains("mIoU"));
    // A network without decoders has nothing to measure.
    let plain = Model::new(tiny_model(Arch::Mimic), Device::Cpu, 0);
    let e = quality::measure(&plain, &ds, 4, 4, Device::Cpu).unwrap_err();
    assert!(e.to_string().contains("multi-task"), "{e}");

    let mut policy = Policy::load(&run, Device::Cpu, Pick::Last).unwrap();
    common::drive_town01(&mut policy, 10, |_, _, _, _| {});
}
