//! A training run killed mid-way resumes to exactly the weights and metrics
//! of the uninterrupted run. Alone in its own test binary: libtorch's
//! random generator (dropout, init) is process-global, and another test
//! drawing from it in parallel would change the draws.

mod common;

use std::path::Path;

use agent::data::Dataset;
use agent::train::{self, NetKind, Options, Pick, RunDir, metrics};
use common::{one_thread, tiny_config};
use tch::Device;

fn opts(stop_after: Option<u64>) -> Options {
    Options {
        device: Device::Cpu,
        progress: false,
        stop_after,
    }
}

fn weights(run: &Path) -> Vec<(String, tch::Tensor)> {
    let (_, model, _) = RunDir(run.to_path_buf())
        .load_model(Device::Cpu, Pick::Stale)
        .unwrap();
    let mut v: Vec<_> = model.vs.variables().into_iter().collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

#[test]
fn a_killed_run_resumes_to_identical_weights_and_metrics() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("data");
    agent::data::synthetic::write(&dir, 2, 40, 7).unwrap();
    let ds = Dataset::open(&dir, None).unwrap();
    let mut cfg = tiny_config(NetKind::Squeeze, 4, 10);
    cfg.log_every = 4;
    let whole = tmp.path().join("whole");
    let s = train::train(&cfg, &ds, None, None, &whole, &opts(None)).unwrap();
    assert_eq!(s.steps, 10);
    assert!(s.last_loss.is_some_and(f64::is_finite));
    // Run again at its end, it trains nothing and logs no loss.
    let again = train::train(&cfg, &ds, None, None, &whole, &opts(None)).unwrap();
    assert_eq!((again.steps, again.last_loss), (10, None));

    let cut = tmp.path().join("cut");
    let a = train::train(&cfg, &ds, None, None, &cut, &opts(Some(6))).unwrap();
    assert_eq!(a.steps, 6);
    let b = train::train(&cfg, &ds, None, None, &cut, &opts(None)).unwrap();
    assert_eq!(b.steps, 10);

    let (w1, w2) = (weights(&whole), weights(&cut));
    assert_eq!(w1.len(), w2.len());
    for ((k1, t1), (k2, t2)) in w1.iter().zip(&w2) {
        assert_eq!(k1, k2);
        assert!(t1.equal(t2), "{k1} differs after resuming");
    }
    let m1 = metrics::read(&RunDir(whole).metrics()).unwrap();
    let m2 = metrics::read(&RunDir(cut.clone()).metrics()).unwrap();
    let losses = |m: &[metrics::Record]| -> Vec<(u64, u64)> {
        m.iter()
            .filter_map(|r| match r {
                metrics::Record::Train { step, loss, .. } => Some((*step, loss.to_bits())),
                _ => None,
            })
            .collect()
    };
    assert_eq!(losses(&m1), losses(&m2));
    assert!(RunDir(cut).plot().exists());
}
