//! The ablation switches of the paper's supplementary material, on tiny
//! networks: mimic-loss terms switched off give their embeddings no
//! gradient, `--mimic-hours` masks exactly the frames it says, and an
//! intention subset changes the squeeze network's input width and nothing
//! else.

mod common;

use std::path::Path;

use agent::data::FRAMES_PER_HOUR;
use agent::embed;
use agent::loss::{self, Embeddings, MimicTerm, MimicWeights};
use agent::model::{Arch, IntentionSet, Model, ModelConfig};
use agent::speed::random_input;
use agent::train::{self, MimicTargets, NetKind, Pick, RunDir, TrainConfig};
use common::{one_thread, tiny_config, tiny_model};
use tch::{Device, Kind, Tensor};

fn random_embeddings(n: i64) -> Embeddings {
    let r = |w| Tensor::rand([n, w], (Kind::Float, Device::Cpu));
    Embeddings {
        p: r(512),
        m: r(128),
        i: r(128),
        c: None,
    }
}

/// The gradient each embedding's layers get from the mimic loss alone.
fn mimic_grads(weights: MimicWeights) -> [f64; 3] {
    let m = Model::new(tiny_model(Arch::Mimic), Device::Cpu, 3);
    let out = m
        .net
        .forward_t(&random_input(Arch::Mimic, 4, Device::Cpu), true);
    let e = random_embeddings(4);
    loss::weighted_mimic_loss(&out, &e, &weights, None).backward();
    [
        common::grad_norm(&m, "rgb_perception."),
        common::grad_norm(&m, "head.speed_in"),
        common::grad_norm(&m, "rgb_intentions."),
    ]
}

#[test]
fn a_switched_off_mimic_term_gives_its_embedding_no_gradient() {
    one_thread();
    let all = MimicWeights::default();
    let [p, m, i] = mimic_grads(all);
    assert!(p > 0.0 && m > 0.0 && i > 0.0, "{p} {m} {i}");
    // Only segmentation (Table 5's "only seg"): the intentions ResNet and
    // the speed encoder get nothing from the mimic loss.
    let [p, m, i] = mimic_grads(all.only(&[MimicTerm::P]));
    assert!(p > 0.0, "{p}");
    assert_eq!((m, i), (0.0, 0.0));
    // Only intentions (and speed).
    let [p, m, i] = mimic_grads(all.only(&[MimicTerm::I, MimicTerm::M]));
    assert_eq!(p, 0.0);
    assert!(m > 0.0 && i > 0.0, "{m} {i}");
    // A weight set to 0 by --mimic-weights is the same switch.
    let no_i = all.with_lambdas("i=0").unwrap();
    assert_eq!(mimic_grads(no_i)[2], 0.0);
}

#[test]
fn mimic_weights_are_the_papers_lambdas_and_scale_their_terms() {
    let d = MimicWeights::default();
    let [p, m, i] = d.lambdas();
    assert!((p - 0.02881).abs() < 1e-9 && (m - 0.00938).abs() < 1e-9 && (i - p).abs() < 1e-12);
    let half = d.with_lambdas("p=0.0144").unwrap();
    assert!((half.lambdas()[0] - 0.0144).abs() < 1e-12);
    assert_eq!((half.m, half.i), (d.m, d.i));
    for bad in ["q=1", "p", "p=x", "p=-1", "p=NaN"] {
        assert!(d.with_lambdas(bad).is_err(), "{bad}");
    }
    // The loss is linear in each weight: doubling the intentions weight
    // adds the intentions term once more.
    one_thread();
    let m = Model::new(tiny_model(Arch::Mimic), Device::Cpu, 4);
    let out = tch::no_grad(|| {
        m.net
            .forward_t(&random_input(Arch::Mimic, 3, Device::Cpu), false)
    });
    let e = random_embeddings(3);
    let at = |w: MimicWeights| loss::weighted_mimic_loss(&out, &e, &w, None).double_value(&[]);
    let only_i = at(d.only(&[MimicTerm::I]));
    let doubled = d
        .with_lambdas(&format!("i={}", 2.0 * d.lambdas()[2]))
        .unwrap();
    let want = at(d) + only_i;
    assert!(
        (at(doubled) - want).abs() < 1e-5 * want,
        "{} {want}",
        at(doubled)
    );
    // The default weights give the original's formula, bit for bit.
    assert_eq!(at(d), loss::mimic_loss(&out, &e).double_value(&[]));
}

#[test]
fn mimic_hours_mask_exactly_the_frames_of_those_hours() {
    one_thread();
    let hour = FRAMES_PER_HOUR as i64;
    let index = Tensor::from_slice(&[0i64, hour - 1, hour, 2 * hour - 1, 2 * hour]);
    let mask = |h: f64| -> Vec<f32> { Vec::try_from(agent::data::annotated(&index, h)).unwrap() };
    assert_eq!(mask(1.0), vec![1.0, 1.0, 0.0, 0.0, 0.0]);
    assert_eq!(mask(2.0), vec![1.0, 1.0, 1.0, 1.0, 0.0]);
    assert_eq!(mask(0.0), vec![0.0; 5]);
    // The masked loss is the loss of the annotated rows alone…
    let m = Model::new(tiny_model(Arch::Mimic), Device::Cpu, 5);
    let out = m
        .net
        .forward_t(&random_input(Arch::Mimic, 5, Device::Cpu), true);
    let e = random_embeddings(5);
    let w = MimicWeights::default();
    let masked =
        loss::weighted_mimic_loss(&out, &e, &w, Some(&agent::data::annotated(&index, 1.0)));
    let rows = Tensor::from_slice(&[0i64, 1]);
    let pick = |t: &Tensor| t.index_select(0, &rows);
    let kept = agent::model::Output {
        branches: pick(&out.branches),
        speed: pick(&out.speed),
        p: pick(&out.p),
        m: pick(&out.m),
        i: pick(&out.i),
        side: None,
    };
    let alone = loss::weighted_mimic_loss(&kept, &e.select(&rows, Device::Cpu), &w, None);
    let (a, b) = (masked.double_value(&[]), alone.double_value(&[]));
    assert!((a - b).abs() < 1e-6 * b, "{a} {b}");
    // …and a batch without an annotated frame gives 0 and no gradient.
    let none = loss::weighted_mimic_loss(&out, &e, &w, Some(&agent::data::annotated(&index, 0.0)));
    assert_eq!(none.double_value(&[]), 0.0);
    none.backward();
    assert_eq!(common::grad_norm(&m, "rgb_intentions."), 0.0);
}

#[test]
fn training_honours_the_intention_subset_and_the_mimic_settings() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = common::synthetic(&tmp.path().join("data"));
    // A squeeze network given the light intention only trains, is saved
    // with its subset, and gives embeddings for a mimic network.
    let sq = tmp.path().join("squeeze-light");
    let light: IntentionSet = "light".parse().unwrap();
    let cfg = TrainConfig {
        intentions: light,
        ..tiny_config(NetKind::Squeeze, 4, 4)
    };
    train::train(&cfg, &ds, None, None, &sq, &common::quiet()).unwrap();
    let saved = RunDir(sq.clone()).read_config().unwrap();
    assert_eq!(saved.intentions, light);
    let (_, model, _) = RunDir(sq.clone())
        .load_model(Device::Cpu, Pick::Stale)
        .unwrap();
    assert_eq!(model.net.config().intentions, light);
    let e = embed::cached(&sq, Pick::Stale, &ds, Device::Cpu, false).unwrap();
    assert_eq!(e.i.size(), [ds.len() as i64, 128]);

    // Mimic loss on the first 0 hours: the mimic term is 0 at every step
    // (SAM-NM's loss); on all of them, it is not.
    let targets = MimicTargets {
        train: e,
        val: None,
    };
    let run = |name: &str, cfg: TrainConfig| {
        let dir = tmp.path().join(name);
        train::train(&cfg, &ds, None, Some(&targets), &dir, &common::quiet()).unwrap();
        common::logged_aux(&dir)
    };
    let none = run(
        "mimic-0h",
        TrainConfig {
            mimic_hours: Some(0.0),
            log_every: 1,
            ..tiny_config(NetKind::Mimic, 4, 3)
        },
    );
    assert_eq!(none, vec![0.0; 3]);
    let all = run(
        "mimic-all",
        TrainConfig {
            log_every: 1,
            ..tiny_config(NetKind::Mimic, 4, 3)
        },
    );
    assert!(all.iter().all(|&m| m > 0.0), "{all:?}");
    // The settings are part of the run: a resume with others is refused.
    let other = TrainConfig {
        mimic_weights: MimicWeights::default().only(&[MimicTerm::P]),
        log_every: 1,
        ..tiny_config(NetKind::Mimic, 4, 3)
    };
    let e = train::train(
        &other,
        &ds,
        None,
        Some(&targets),
        &tmp.path().join("mimic-all"),
        &common::quiet(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("config"), "{e}");
}

#[test]
fn an_intention_subset_changes_the_input_width_and_nothing_else() {
    one_thread();
    let shapes = |set: IntentionSet| {
        let cfg = ModelConfig {
            intentions: set,
            ..tiny_model(Arch::Squeeze)
        };
        let m = Model::new(cfg, Device::Cpu, 9);
        let mut v: Vec<(String, Vec<i64>)> =
            m.vs.variables()
                .into_iter()
                .map(|(k, t)| (k, t.size()))
                .collect();
        v.sort();
        (m, v)
    };
    let (_, all) = shapes(IntentionSet::ALL);
    let ped: IntentionSet = "pedestrian".parse().unwrap();
    let (m, one) = shapes(ped);
    assert_eq!(all.len(), one.len());
    for ((ka, sa), (kb, sb)) in all.iter().zip(&one) {
        assert_eq!(ka, kb);
        if ka == "intentions.0.weight" {
            assert_eq!(
                (sa.as_slice(), sb.as_slice()),
                (&[128, 3][..], &[128, 1][..])
            );
        } else {
            assert_eq!(sa, sb, "{ka}");
        }
    }
    // The stored (N, 3) intentions still go in; only the kept column
    // moves the output.
    let input = random_input(Arch::Squeeze, 2, Device::Cpu);
    let run = |ints: &Tensor| {
        let x = agent::model::Input {
            seg: input.seg.as_ref().map(|t| t.shallow_clone()),
            rgb: None,
            speed: input.speed.shallow_clone(),
            intentions: Some(ints.shallow_clone()),
        };
        tch::no_grad(|| m.net.forward_t(&x, false).branches)
    };
    let base = input.intentions.as_ref().unwrap();
    let other = base.copy();
    let _ = other.narrow(1, 0, 2).fill_(0.5);
    assert!(
        run(base).equal(&run(&other)),
        "light and vehicle must not matter"
    );
    let moved = base.copy();
    let _ = moved.narrow(1, 2, 1).fill_(0.0);
    assert!(
        !run(base).equal(&run(&moved)),
        "the pedestrian intention must"
    );
}

#[test]
fn ablation_settings_are_checked_and_old_configs_still_read() {
    let squeeze = TrainConfig::profile(train::Profile::Cpu, NetKind::Squeeze);
    // A config without the new fields (every run before them) reads with
    // SAM's settings, and a default config writes none of them.
    let ron = ron::ser::to_string(&squeeze).unwrap();
    assert!(
        !ron.contains("intentions") && !ron.contains("mimic"),
        "{ron}"
    );
    let back = TrainConfig::from_ron(&ron, Path::new("config.ron")).unwrap();
    assert_eq!(back, squeeze);
    let ped = TrainConfig {
        intentions: "pedestrian".parse().unwrap(),
        ..squeeze.clone()
    };
    let ron = ron::ser::to_string(&ped).unwrap();
    assert_eq!(TrainConfig::from_ron(&ron, Path::new("c")).unwrap(), ped);
    // Intentions are the squeeze network's input; mimic-loss settings the
    // mimic network's.
    let bad = TrainConfig {
        net: NetKind::Mimic,
        ..ped
    };
    assert_eq!(bad.check().unwrap_err().0, "intentions");
    let bad = TrainConfig {
        mimic_hours: Some(5.0),
        ..squeeze.clone()
    };
    assert!(bad.check().unwrap_err().1.contains("mimic network"));
    let bad = TrainConfig {
        net: NetKind::Mimic,
        mimic_hours: Some(-1.0),
        ..squeeze
    };
    assert_eq!(bad.check().unwrap_err().0, "mimic_hours");
}
