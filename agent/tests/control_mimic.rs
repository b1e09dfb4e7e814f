//! The control mimic (the paper's comparable baseline for LBC): the mimic
//! architecture learning the squeeze network's controls for every command
//! at every frame. Its loss by hand, its teacher's controls cached with
//! the embeddings, training that lowers the loss, a round-tripped
//! checkpoint, and a few frames driven in the simulator.

mod common;

use agent::embed;
use agent::loss::{self, Targets};
use agent::model::{Arch, Model};
use agent::policy::Policy;
use agent::speed::random_input;
use agent::train::{self, MimicTargets, NetKind, Pick, RunDir};
use common::{one_thread, tiny_config, tiny_model};
use tch::{Device, Kind, Tensor};

#[test]
fn the_whitebox_loss_is_the_control_loss_on_every_branch() {
    one_thread();
    let m = Model::new(tiny_model(Arch::Mimic), Device::Cpu, 2);
    let out = m
        .net
        .forward_t(&random_input(Arch::Mimic, 2, Device::Cpu), true);
    let teacher = Tensor::rand([2, 4, 3], (Kind::Float, Device::Cpu));
    // By hand: 0.95 / N · Σ_frames Σ_branches (0.5|Δs| + 0.45|Δt| + 0.05|Δb|).
    let b: Vec<f32> = Vec::try_from(out.branches.detach().view([-1])).unwrap();
    let t: Vec<f32> = Vec::try_from(teacher.view([-1])).unwrap();
    let w = [0.5, 0.45, 0.05];
    let by_hand: f64 = (0..24)
        .map(|k| w[k % 3] * (b[k] - t[k]).abs() as f64)
        .sum::<f64>()
        * 0.95
        / 2.0;
    let got = loss::whitebox_loss(&out, &teacher).double_value(&[]);
    assert!((got - by_hand).abs() < 1e-5, "{got} vs {by_hand}");
    // Both frames follow the lane, so the expert's control loss trains
    // branch 0 only; the whitebox loss trains all four.
    let targets = Targets {
        controls: Tensor::rand([2, 3], (Kind::Float, Device::Cpu)),
        branch: Tensor::from_slice(&[0i64, 0]),
        speed: Tensor::from_slice(&[3.0f32, 4.0]),
    };
    let grads = |l: Tensor| {
        for (_, v) in m.vs.variables() {
            let mut g = v.grad();
            if g.defined() {
                let _ = g.zero_();
            }
        }
        l.backward();
        let vars = m.vs.variables();
        (0..4)
            .map(|k| {
                let g = vars[&format!("head.branch.{k}.2.weight")].grad();
                if g.defined() {
                    g.abs().sum(Kind::Float).double_value(&[])
                } else {
                    0.0
                }
            })
            .collect::<Vec<f64>>()
    };
    let expert = grads(loss::control_loss(&out, &targets));
    assert!(
        expert[0] > 0.0 && expert[1..].iter().all(|&g| g == 0.0),
        "{expert:?}"
    );
    let out = m
        .net
        .forward_t(&random_input(Arch::Mimic, 2, Device::Cpu), true);
    let whitebox = grads(loss::loss_whitebox(&out, &targets, &teacher).total);
    assert!(whitebox.iter().all(|&g| g > 0.0), "{whitebox:?}");
}

#[test]
fn control_mimic_trains_from_the_squeeze_controls_round_trips_and_drives() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = common::synthetic(&tmp.path().join("data"));
    let sq = tmp.path().join("squeeze");
    train::train(
        &tiny_config(NetKind::Squeeze, 4, 6),
        &ds,
        None,
        None,
        &sq,
        &common::quiet(),
    )
    .unwrap();
    // The cache holds the teacher's controls for every branch, equal to
    // its forward pass.
    let e = embed::cached(&sq, Pick::Stale, &ds, Device::Cpu, false).unwrap();
    let c = e.c.as_ref().expect("controls cached");
    assert_eq!(c.size(), [ds.len() as i64, 4, 3]);
    let (_, teacher, _) = RunDir(sq.clone())
        .load_model(Device::Cpu, Pick::Stale)
        .unwrap();
    let mut readers = ds.readers().unwrap();
    let needs = agent::data::Needs {
        seg: true,
        rgb: false,
    };
    let b = agent::data::loader::read_batch(&ds, &mut readers, &[3, 61], needs).unwrap();
    let out = tch::no_grad(|| teacher.net.forward_t(&b.to_device(Device::Cpu).0, false));
    let sel = e.select(&b.index_tensor(), Device::Cpu);
    assert!(
        out.branches
            .allclose(sel.c.as_ref().unwrap(), 1e-5, 1e-5, false)
    );
    let again = embed::cached(&sq, Pick::Stale, &ds, Device::Cpu, false).unwrap();
    assert!(again.c.unwrap().equal(c));

    // Training lowers its loss.
    let targets = MimicTargets {
        train: e,
        val: None,
    };
    let run = tmp.path().join("control-mimic");
    let mut cfg = tiny_config(NetKind::ControlMimic, 8, 60);
    cfg.log_every = 10;
    train::train(&cfg, &ds, None, Some(&targets), &run, &common::quiet()).unwrap();
    let losses = common::train_losses(&run);
    assert_eq!(losses.len(), 6);
    assert!(
        losses[5] < 0.8 * losses[0],
        "control-mimic loss did not fall: {losses:?}"
    );
    // Without the squeeze network's outputs it refuses to train.
    let e = train::train(
        &cfg,
        &ds,
        None,
        None,
        &tmp.path().join("x"),
        &common::quiet(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("--squeeze"), "{e}");

    // Its checkpoint is its own network, of the mimic architecture.
    let (loaded, model, _) = RunDir(run.clone())
        .load_model(Device::Cpu, Pick::Last)
        .unwrap();
    assert_eq!(loaded.net, NetKind::ControlMimic);
    assert_eq!(model.net.config().arch, Arch::Mimic);

    // It drives: a few frames of a Town01 route from its camera.
    let mut policy = Policy::load(&run, Device::Cpu, Pick::Last).unwrap();
    common::drive_town01(&mut policy, 10, |_, _, _, _| {});
}
