//! Grad-CAM end to end on tiny networks and a synthetic dataset: one map
//! per backbone and frame, each in [0, 1] with its peak at 1, the same
//! maps twice, the capturing pass computing the same controls as the plain
//! one, and a figure of the expected size.

mod common;

use agent::data::Dataset;
use agent::data::Needs;
use agent::data::loader::read_batch;
use agent::model::{Arch, Model};
use agent::probe;
use agent::saliency::{self, Target};
use common::{one_thread, tiny_model};
use tch::Device;

fn maps(nets: &[(&str, &Model)], ds: &Dataset, layer: usize) -> Vec<saliency::Frame> {
    let situations = probe::situations(ds, false).unwrap();
    let frames = saliency::pick(&situations, None, 3);
    saliency::saliency(nets, ds, &frames, &situations, Target::Throttle, layer).unwrap()
}

#[test]
fn each_backbone_gets_a_normalised_map_per_frame_and_the_same_one_twice() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    agent::data::synthetic::write(tmp.path(), 2, 20, 3).unwrap();
    let ds = Dataset::open(tmp.path(), None).unwrap();
    let squeeze = Model::new(tiny_model(Arch::Squeeze), Device::Cpu, 1);
    let mimic = Model::new(tiny_model(Arch::Mimic), Device::Cpu, 2);
    let nets = [("sq", &squeeze), ("mi", &mimic)];
    for layer in [3, 4] {
        let a = maps(&nets, &ds, layer);
        assert_eq!(a.len(), 3);
        for f in &a {
            let names: Vec<(&str, &str)> =
                f.maps.iter().map(|m| (m.net.as_str(), m.branch)).collect();
            assert_eq!(
                names,
                [("sq", "seg"), ("mi", "perception"), ("mi", "intentions")]
            );
            for m in &f.maps {
                assert_eq!(m.values.len(), 200 * 88);
                assert!(
                    m.values.iter().all(|v| (0.0..=1.0).contains(v)),
                    "{}",
                    m.branch
                );
                let peak = m.values.iter().cloned().fold(0.0f32, f32::max);
                assert!(peak == 0.0 || peak > 0.9, "peak {peak}");
            }
        }
        let b = maps(&nets, &ds, layer);
        for (fa, fb) in a.iter().zip(&b) {
            for (ma, mb) in fa.maps.iter().zip(&fb.maps) {
                assert_eq!(ma.values, mb.values);
            }
        }
        let img = saliency::figure(&a, "test");
        assert_eq!(img.dimensions(), (5 * 400, 44 + 3 * (176 + 34)));
    }
}

#[test]
fn the_capturing_pass_computes_what_the_plain_pass_does() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    agent::data::synthetic::write(tmp.path(), 1, 8, 5).unwrap();
    let ds = Dataset::open(tmp.path(), None).unwrap();
    let needs = Needs {
        seg: true,
        rgb: true,
    };
    let mut readers = ds.readers().unwrap();
    let b = read_batch(&ds, &mut readers, &[0, 3, 7], needs).unwrap();
    let (input, _) = b.to_device(Device::Cpu);
    for arch in [Arch::Squeeze, Arch::Mimic] {
        let m = Model::new(tiny_model(arch), Device::Cpu, 4);
        let plain = tch::no_grad(|| m.net.forward_t(&input, false));
        let (captured, features) = m.net.forward_capture(&input, 2);
        assert_eq!(plain.controls(&b.branch), captured.controls(&b.branch));
        let want = if arch == Arch::Squeeze { 1 } else { 2 };
        assert_eq!(features.len(), want);
        // Layer 2 of a ResNet at 88 × 200: stride 8.
        assert_eq!(features[0].1.size()[2..], [11, 25]);
        assert!(m.net.forward_capture(&input, 5).1.is_empty());
    }
}
