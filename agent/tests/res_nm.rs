//! Res-NM (the paper's Res101-NM): bottleneck ResNets with torchvision's
//! shapes and names, a single-ResNet network with about the parameters of
//! the mimic network's two, that trains, round-trips and drives.

mod common;

use agent::model::{Arch, Backbone, Depth, Model, ModelConfig, ResNet};
use agent::policy::Policy;
use agent::speed::random_input;
use agent::train::{self, NetKind, Pick, Profile, RunDir, TrainConfig};
use common::{one_thread, tiny_config};
use tch::{Device, Kind, nn};

/// Trainable scalars of a ResNet at full width, without its fc (whose
/// input differs from torchvision's: the original pools to C×1×3).
fn backbone_params(depth: Depth) -> (i64, Vec<String>) {
    let vs = nn::VarStore::new(Device::Cpu);
    let bb = Backbone {
        depth,
        width: 1.0,
        zero_residual: false,
    };
    let _net = ResNet::new(vs.root(), &bb, 3, 10);
    let vars = vs.variables();
    let n = vs
        .trainable_variables()
        .iter()
        .map(|t| t.numel() as i64)
        .sum::<i64>()
        - vars["fc.weight"].numel() as i64
        - vars["fc.bias"].numel() as i64;
    let mut names: Vec<String> = vars.into_keys().collect();
    names.sort();
    (n, names)
}

#[test]
fn resnets_have_torchvisions_parameter_counts_and_names() {
    one_thread();
    // torchvision's resnet{18,34,50,101} parameter counts minus their fc.
    for (depth, want) in [
        (Depth::ResNet18, 11_689_512 - 513_000),
        (Depth::ResNet34, 21_797_672 - 513_000),
        (Depth::ResNet50, 25_557_032 - 2_049_000),
        (Depth::ResNet101, 44_549_160 - 2_049_000),
    ] {
        let (n, names) = backbone_params(depth);
        assert_eq!(n, want, "{depth:?}");
        if depth.expansion() == 4 {
            for name in [
                "layer1.0.conv3.weight",
                "layer1.0.bn3.running_var",
                "layer1.0.downsample.0.weight",
                "layer3.5.conv2.weight",
            ] {
                assert!(names.iter().any(|n| n == name), "{depth:?}: no {name}");
            }
        }
    }
}

#[test]
fn res_nm_matches_the_mimic_networks_size_in_both_profiles() {
    one_thread();
    for profile in [Profile::Cpu, Profile::Paper] {
        let size = |net| {
            let c = TrainConfig::profile(profile, net);
            Model::new(c.model(), Device::Cpu, 0).parameters() as f64
        };
        let (res, mimic) = (size(NetKind::ResNm), size(NetKind::SamNm));
        // Measured: 1.24 in the CPU profile (4.19 M vs 3.38 M: the quarter-
        // width ResNet50's 4×-expanded last stage makes its fc large), 1.06
        // in the paper's (ResNet101 vs two ResNet34s).
        let ratio = res / mimic;
        println!("{profile:?}: Res-NM {res} / mimic {mimic} = {ratio:.3}");
        assert!(
            (0.85..1.3).contains(&ratio),
            "{profile:?}: Res-NM {res} vs mimic {mimic} parameters"
        );
    }
    let cpu = TrainConfig::profile(Profile::Cpu, NetKind::ResNm);
    assert_eq!(cpu.backbone.depth, Depth::ResNet50);
    let paper = TrainConfig::profile(Profile::Paper, NetKind::ResNm);
    assert_eq!(paper.backbone.depth, Depth::ResNet101);
    // Res-NM alone starts its blocks as the identity; the others keep the
    // original's init.
    assert!(cpu.backbone.zero_residual && paper.backbone.zero_residual);
    for net in [
        NetKind::Squeeze,
        NetKind::Mimic,
        NetKind::SamNm,
        NetKind::Cilrs,
    ] {
        for profile in [Profile::Cpu, Profile::Paper] {
            assert!(!TrainConfig::profile(profile, net).backbone.zero_residual);
        }
    }
}

#[test]
fn a_folded_bottleneck_network_computes_what_the_unfolded_one_does() {
    one_thread();
    let cfg = ModelConfig {
        arch: Arch::ResNm,
        backbone: Backbone {
            depth: Depth::ResNet50,
            width: 0.125,
            zero_residual: false,
        },
        intentions: Default::default(),
    };
    let mut m = Model::new(cfg, Device::Cpu, 4);
    // Move the batch-norm statistics off their init, so folding matters.
    let input = random_input(Arch::ResNm, 3, Device::Cpu);
    for _ in 0..3 {
        tch::no_grad(|| m.net.forward_t(&input, true));
    }
    let plain = tch::no_grad(|| m.net.forward_t(&input, false));
    m.net.fold(Kind::Float);
    let folded = tch::no_grad(|| m.net.forward_t(&input, false));
    assert!(
        plain.branches.allclose(&folded.branches, 1e-4, 1e-4, false),
        "folding changed the outputs"
    );
    assert_eq!(plain.p.size(), [3, 512]);
    assert_eq!(plain.i.size(), [3, 128]);
}

#[test]
fn res_nm_trains_round_trips_and_drives() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = common::synthetic(&tmp.path().join("data"));
    let run = tmp.path().join("res-nm");
    let mut cfg = tiny_config(NetKind::ResNm, 8, 60);
    cfg.backbone.depth = Depth::ResNet50;
    cfg.backbone.zero_residual = true;
    cfg.log_every = 10;
    train::train(&cfg, &ds, None, None, &run, &common::quiet()).unwrap();
    let losses = common::train_losses(&run);
    assert!(
        losses[losses.len() - 1] < 0.8 * losses[0],
        "Res-NM loss did not fall: {losses:?}"
    );
    let (loaded, model, _) = RunDir(run.clone())
        .load_model(Device::Cpu, Pick::Last)
        .unwrap();
    assert_eq!(loaded.net, NetKind::ResNm);
    assert_eq!(model.net.config().arch, Arch::ResNm);
    assert_eq!(model.net.config().backbone.depth, Depth::ResNet50);

    let mut policy = Policy::load(&run, Device::Cpu, Pick::Last).unwrap();
    common::drive_town01(&mut policy, 10, |_, _, _, _| {});
}
