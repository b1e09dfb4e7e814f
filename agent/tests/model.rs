//! The networks' shapes, the losses on hand-computed examples, and where
//! the gradients go.

mod common;

use agent::loss::{self, Embeddings, Targets};
use agent::model::{Arch, Backbone, Depth, Input, Model, ModelConfig, Output, ResNet, one_hot};
use agent::speed::{random_input, random_targets};
use common::{one_thread, tiny_model};
use tch::{Device, Kind, Tensor};

fn output(branches: &[f32], speed: &[f32]) -> Output {
    let n = speed.len() as i64;
    Output {
        branches: Tensor::from_slice(branches).view([n, 4, 3]),
        speed: Tensor::from_slice(speed),
        p: Tensor::zeros([n, 512], (Kind::Float, Device::Cpu)),
        m: Tensor::zeros([n, 128], (Kind::Float, Device::Cpu)),
        i: Tensor::zeros([n, 128], (Kind::Float, Device::Cpu)),
        side: None,
    }
}

fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-5 * (1.0 + b.abs()), "{a} vs {b}");
}

#[test]
fn output_shapes_of_every_network() {
    one_thread();
    for arch in [Arch::Squeeze, Arch::Mimic, Arch::Single] {
        let m = Model::new(tiny_model(arch), Device::Cpu, 1);
        let out = m.net.forward_t(&random_input(arch, 3, Device::Cpu), false);
        assert_eq!(out.branches.size(), [3, 4, 3], "{arch:?}");
        assert_eq!(out.speed.size(), [3]);
        assert_eq!(out.p.size(), [3, 512]);
        assert_eq!(out.m.size(), [3, 128]);
        // CILRS has no intentions embedding.
        let i = if arch == Arch::Single { 0 } else { 128 };
        assert_eq!(out.i.size(), [3, i]);
        // M and (for the squeeze network) I are post-ReLU.
        assert!(out.m.min().double_value(&[]) >= 0.0);
        if arch == Arch::Squeeze {
            assert!(out.i.min().double_value(&[]) >= 0.0);
        }
    }
}

#[test]
fn resnet34_pools_88x200_to_512x1x3() {
    one_thread();
    let bb = Backbone {
        depth: Depth::ResNet34,
        width: 1.0,
        zero_residual: false,
    };
    assert_eq!(ResNet::flat_features(&bb), 1536);
    let vs = tch::nn::VarStore::new(Device::Cpu);
    let r = ResNet::new(vs.root(), &bb, 6, 512);
    let y = tch::no_grad(|| {
        r.forward_t(
            &Tensor::zeros([1, 6, 88, 200], (Kind::Float, Device::Cpu)),
            false,
        )
    });
    assert_eq!(y.size(), [1, 512]);
    // torchvision's ResNet34 has 21.28 M parameters without its fc; ours
    // differs by conv1 (6 inputs instead of 3) and the fc (1536 → 512).
    let n: i64 = vs
        .trainable_variables()
        .iter()
        .map(|t| t.numel() as i64)
        .sum();
    let torchvision_body = 21_797_672 - (512 * 1000 + 1000);
    let expected = torchvision_body + 3 * 64 * 49 + 1536 * 512 + 512;
    assert_eq!(n, expected);
}

#[test]
fn linear_layers_start_with_bias_one_tenth() {
    let m = Model::new(tiny_model(Arch::Squeeze), Device::Cpu, 1);
    let vars = m.vs.variables();
    let bias = &vars["head.joint.bias"];
    assert!(bias.allclose(&bias.full_like(0.1), 0.0, 0.0, false));
    let w = &vars["head.joint.weight"];
    // The weights are f32, drawn up to the bound as libtorch stores it: the
    // f64 bound rounded to f32 (here a little above it), which a draw can hit.
    let bound = (6.0f64 / (768.0 + 512.0)).sqrt() as f32 as f64;
    assert!(w.abs().max().double_value(&[]) <= bound);
}

#[test]
fn one_hot_puts_each_label_in_its_channel() {
    let labels = Tensor::from_slice(&[0u8, 3, 5, 1]).view([1, 2, 2]);
    let h = one_hot(&labels);
    assert_eq!(h.size(), [1, 6, 2, 2]);
    assert_eq!(h.sum(Kind::Float).double_value(&[]), 4.0);
    assert_eq!(h.double_value(&[0, 3, 0, 1]), 1.0);
    assert_eq!(h.double_value(&[0, 5, 1, 0]), 1.0);
    assert_eq!(h.double_value(&[0, 0, 1, 0]), 0.0);
}

#[test]
fn control_loss_by_hand() {
    // Two frames: the first follows lane (branch 0), the second turns right
    // (branch 2). Every branch predicts (0.1, 0.5, 0.0).
    let pred: Vec<f32> = (0..8).flat_map(|_| [0.1f32, 0.5, 0.0]).collect();
    let out = output(&pred, &[0.0, 0.0]);
    let t = Targets {
        controls: Tensor::from_slice(&[0.3f32, 0.5, 0.0, -0.2, 0.0, 1.0]).view([2, 3]),
        branch: Tensor::from_slice(&[0i64, 2]),
        speed: Tensor::from_slice(&[0.0f32, 0.0]),
    };
    // Frame 1: 0.5·0.2 = 0.1. Frame 2: 0.5·0.3 + 0.45·0.5 + 0.05·1 = 0.425.
    let expected = 0.95 * (0.1 + 0.425) / 2.0;
    close(loss::control_loss(&out, &t).double_value(&[]), expected);
}

#[test]
fn only_the_commanded_branch_is_trained_and_goal_frames_not_at_all() {
    let pred = Tensor::zeros([3, 4, 3], (Kind::Float, Device::Cpu)).set_requires_grad(true);
    let out = Output {
        branches: pred.shallow_clone(),
        ..output(&[0.0; 36], &[0.0; 3])
    };
    let t = Targets {
        controls: Tensor::ones([3, 3], (Kind::Float, Device::Cpu)),
        branch: Tensor::from_slice(&[1i64, 3, -1]),
        speed: Tensor::zeros([3], (Kind::Float, Device::Cpu)),
    };
    loss::control_loss(&out, &t).backward();
    let g = pred.grad().abs().sum_dim_intlist(-1, false, Kind::Float);
    let nonzero: Vec<(i64, i64)> = (0..3)
        .flat_map(|n| (0..4).map(move |k| (n, k)))
        .filter(|&(n, k)| g.double_value(&[n, k]) > 0.0)
        .collect();
    assert_eq!(nonzero, vec![(0, 1), (1, 3)]);
}

#[test]
fn speed_loss_keeps_the_double_division_by_the_batch() {
    let out = output(&[0.0; 24], &[1.0, 0.5]);
    let t = Targets {
        controls: Tensor::zeros([2, 3], (Kind::Float, Device::Cpu)),
        branch: Tensor::from_slice(&[0i64, 0]),
        speed: Tensor::from_slice(&[6.0f32, 12.0]),
    };
    // |1 − 0.5| + |0.5 − 1| = 1; × 0.05 / 2².
    close(loss::speed_loss(&out, &t).double_value(&[]), 0.05 / 4.0);
}

#[test]
fn mimic_loss_by_hand_and_zero_when_embeddings_match() {
    let mut out = output(&[0.0; 12], &[0.0]);
    out.p = Tensor::ones([1, 512], (Kind::Float, Device::Cpu));
    out.m = Tensor::full([1, 128], 2.0, (Kind::Float, Device::Cpu));
    let e = Embeddings {
        p: Tensor::zeros([1, 512], (Kind::Float, Device::Cpu)),
        m: Tensor::zeros([1, 128], (Kind::Float, Device::Cpu)),
        i: Tensor::zeros([1, 128], (Kind::Float, Device::Cpu)),
        c: None,
    };
    // 0.067 (0.43 · 512 + 0.14 · 128 · 4).
    let expected = 0.067 * (0.43 * 512.0 + 0.14 * 512.0);
    close(loss::mimic_loss(&out, &e).double_value(&[]), expected);

    one_thread();
    let m = Model::new(tiny_model(Arch::Mimic), Device::Cpu, 3);
    let o = m
        .net
        .forward_t(&random_input(Arch::Mimic, 2, Device::Cpu), false);
    let same = Embeddings {
        p: o.p.detach(),
        m: o.m.detach(),
        i: o.i.detach(),
        c: None,
    };
    assert_eq!(loss::mimic_loss(&o, &same).double_value(&[]), 0.0);
}

#[test]
fn gradients_reach_both_resnets_of_the_mimic_network() {
    one_thread();
    let config = ModelConfig {
        arch: Arch::Mimic,
        ..tiny_model(Arch::Mimic)
    };
    let m = Model::new(config, Device::Cpu, 5);
    let out = m
        .net
        .forward_t(&random_input(Arch::Mimic, 4, Device::Cpu), true);
    let e = Embeddings {
        p: Tensor::rand([4, 512], (Kind::Float, Device::Cpu)),
        m: Tensor::rand([4, 128], (Kind::Float, Device::Cpu)),
        i: Tensor::rand([4, 128], (Kind::Float, Device::Cpu)),
        c: None,
    };
    loss::loss(&out, &random_targets(4, Device::Cpu), Some(&e))
        .total
        .backward();
    assert!(common::grad_norm(&m, "rgb_perception.conv1") > 0.0);
    assert!(common::grad_norm(&m, "rgb_intentions.conv1") > 0.0);
    assert!(common::grad_norm(&m, "head.speed_in") > 0.0);
}

#[test]
fn the_speed_branch_does_not_see_the_speed_input() {
    one_thread();
    let m = Model::new(tiny_model(Arch::Squeeze), Device::Cpu, 2);
    let mut input = random_input(Arch::Squeeze, 2, Device::Cpu);
    let a = m.net.forward_t(&input, false);
    input.speed += 5.0;
    let b = m.net.forward_t(&input, false);
    assert!(a.speed.allclose(&b.speed, 0.0, 0.0, false));
    assert!(!a.branches.allclose(&b.branches, 1e-6, 1e-6, false));
}

#[test]
fn folding_batch_norm_keeps_the_eval_output() {
    one_thread();
    for arch in [Arch::Squeeze, Arch::Mimic, Arch::Single] {
        let mut m = Model::new(tiny_model(arch), Device::Cpu, 4);
        let input = random_input(arch, 3, Device::Cpu);
        // Running statistics away from their initial 0 / 1.
        for _ in 0..3 {
            let _ = m.net.forward_t(&input, true);
        }
        let before = tch::no_grad(|| m.net.forward_t(&input, false));
        m.net.fold(Kind::Float);
        let after = tch::no_grad(|| m.net.forward_t(&input, false));
        let mut pairs = vec![(&after.branches, &before.branches), (&after.p, &before.p)];
        if arch != Arch::Single {
            pairs.push((&after.i, &before.i));
        }
        for (a, b) in pairs {
            let d = (a - b).abs().max().double_value(&[]);
            let scale = b.abs().max().double_value(&[]);
            assert!(
                d <= 1e-4 * scale,
                "{arch:?}: folded differs by {d} of {scale}"
            );
        }
        // Training passes still use the layers themselves.
        let t = m.net.forward_t(&input, true);
        assert_eq!(t.branches.size(), [3, 4, 3]);
    }
}

/// Each row of a batched eval pass is the pass of that row alone, up to
/// rounding: at the CPU profile's width, folded, as driving runs it.
/// libtorch's kernels are not batch-invariant here (rows differ by about
/// 1e-6), which is why lockstep and one-episode-at-a-time runs can end an
/// episode differently (the README gives how often).
#[test]
fn a_batched_pass_gives_each_row_what_it_gives_alone() {
    one_thread();
    for arch in [Arch::Squeeze, Arch::Mimic] {
        let config = ModelConfig {
            arch,
            backbone: Backbone {
                depth: Depth::ResNet18,
                width: 0.25,
                zero_residual: false,
            },
            intentions: Default::default(),
        };
        let mut m = Model::new(config, Device::Cpu, 6);
        m.net.fold(Kind::Float);
        let n = 8;
        let mut input = random_input(arch, n, Device::Cpu);
        input.rgb = input
            .rgb
            .map(|t| t.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2]));
        let all = tch::no_grad(|| m.net.forward_t(&input, false)).branches;
        let row = |t: &Option<Tensor>, k: i64| t.as_ref().map(|t| t.narrow(0, k, 1));
        for k in 0..n {
            let one = Input {
                seg: row(&input.seg, k),
                rgb: row(&input.rgb, k),
                speed: input.speed.narrow(0, k, 1),
                intentions: row(&input.intentions, k),
            };
            let alone = tch::no_grad(|| m.net.forward_t(&one, false)).branches;
            let d = (alone - all.narrow(0, k, 1)).abs().max().double_value(&[]);
            assert!(d < 1e-4, "{arch:?} row {k}: {d}");
        }
    }
}
