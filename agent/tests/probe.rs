//! The open-loop probe on small data: every frame lands in one situation,
//! the expert's decisions are counted from the labels, a network agrees
//! with itself, and only a mimicking network's intentions embedding is
//! compared.

mod common;

use agent::data::Dataset;
use agent::model::{Arch, Model};
use agent::probe::{N, Probed, goes, probe};
use common::{one_thread, tiny_model};
use tch::Device;

#[test]
fn probe_counts_every_frame_and_the_expert_from_the_labels() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    agent::data::synthetic::write(tmp.path(), 2, 40, 3).unwrap();
    let ds = Dataset::open(tmp.path(), None).unwrap();
    let squeeze = Model::new(tiny_model(Arch::Squeeze), Device::Cpu, 1);
    let mimic = Model::new(tiny_model(Arch::Mimic), Device::Cpu, 2);
    let nets = [
        Probed {
            name: "squeeze",
            model: &squeeze,
            mimics: false,
        },
        Probed {
            name: "sam",
            model: &mimic,
            mimics: true,
        },
        Probed {
            name: "sam-nm",
            model: &mimic,
            mimics: false,
        },
    ];
    let r = probe(&nets, &ds, 16, Device::Cpu, false).unwrap();
    assert_eq!(r.frames.iter().sum::<u64>(), ds.len() as u64);

    // The synthetic expert either brakes fully or drives at throttle 0.5.
    let mut readers = ds.readers().unwrap();
    let all: Vec<usize> = (0..ds.len()).collect();
    let b = agent::data::loader::read_batch(
        &ds,
        &mut readers,
        &all,
        agent::data::Needs {
            seg: false,
            rgb: false,
        },
    )
    .unwrap();
    let going = (0..b.n)
        .filter(|&k| goes(b.controls[k * 3 + 1] as f64, b.controls[k * 3 + 2] as f64))
        .count() as u64;
    assert_eq!(r.expert_goes.iter().sum::<u64>(), going);
    assert!(going > 0 && going < ds.len() as u64);

    // The same weights under two names decide alike, frame for frame.
    for s in 0..N {
        assert_eq!(r.cells[1][s].goes, r.cells[2][s].goes);
        assert!(r.cells[0][s].goes <= r.frames[s]);
    }
    assert_eq!(r.compared, vec![false, true, false]);
    assert!(r.intention_spread > 0.0);
    let total: f64 = r.cells[1].iter().map(|c| c.intention_error).sum();
    assert!(
        total > 0.0,
        "an untrained mimic network is not the squeeze one"
    );
    assert_eq!(
        r.cells[2].iter().map(|c| c.intention_error).sum::<f64>(),
        0.0
    );
    let md = r.markdown();
    assert_eq!(md.lines().count(), 2 + N, "{md}");
    assert!(
        md.contains("sam I err") && !md.contains("sam-nm I err"),
        "{md}"
    );
}
