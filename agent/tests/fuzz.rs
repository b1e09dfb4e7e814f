//! Fuzzing the agent's loaders: a run's `config.ron`, checkpoints and
//! embedding caches. Every mutated input ends in `Ok` or in an error naming
//! the file — never a panic, a hang, an abort inside libtorch, or gigabytes
//! asked of the heap. Tensor archives are walked and checksummed in Rust
//! before libtorch reads them (`agent::archive`), so libtorch only ever
//! sees bytes a writer wrote. `SAMDRIVE_FUZZ_CASES=100000 cargo test
//! --release -p agent --test fuzz` is the long run.

mod common;

use std::path::Path;
use std::sync::OnceLock;

use agent::checkpoint::{self, Progress};
use agent::model::{Arch, Model};
use agent::train::{NetKind, Profile, RunDir, TrainConfig};
use fuzz::{byte_mutations, config, judge, mutate, mutations};
use proptest::prelude::*;
use tch::{Device, Kind, Tensor};

#[global_allocator]
static HEAP: cap::Cap<std::alloc::System> = cap::Cap::new(std::alloc::System, fuzz::HEAP_CAP);

fn tiny() -> Model {
    Model::new(common::tiny_model(Arch::Squeeze), Device::Cpu, 1)
}

/// A real checkpoint of the tiny squeeze network, written once.
fn checkpoint_bytes() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        common::one_thread();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("last.ckpt");
        let progress = Progress {
            step: 40,
            lr: 2e-4,
            validations: vec![(20, 0.5)],
            best_step: Some(20),
            ..Progress::default()
        };
        checkpoint::save(&path, &tiny(), None, &progress, &[0.5, 0.25]).unwrap();
        std::fs::read(&path).unwrap()
    })
}

/// Loads a checkpoint the way resuming does: read it, then its weights
/// into the network.
fn resume(path: &Path) -> Result<(), agent::Error> {
    let loaded = checkpoint::load(path)?;
    loaded.restore_model(&mut tiny())
}

/// An embedding cache of `n` frames written as `embed` writes it.
fn cache(path: &Path, n: i64) {
    let t = |w| Tensor::ones([n, w], (Kind::Float, Device::Cpu));
    checkpoint::save_tensors(
        path,
        &[("p", t(512)), ("m", t(128)), ("i", t(128)), ("c", t(12))],
    )
    .unwrap();
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn run_configs(muts in mutations(), squeeze in any::<bool>(), paper in any::<bool>()) {
        let net = if squeeze { NetKind::Squeeze } else { NetKind::Mimic };
        let profile = if paper { Profile::Paper } else { Profile::Cpu };
        let cfg = TrainConfig::profile(profile, net);
        let src = ron::ser::to_string_pretty(&cfg, ron::ser::PrettyConfig::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("config.ron"), mutate(src.as_bytes(), &muts)).unwrap();
        let run = RunDir(dir.path().to_path_buf());
        judge("config.ron", move || run.read_config().map(|_| ())).map_err(TestCaseError::fail)?;
    }
}

proptest! {
    #![proptest_config(config(64))]

    /// A real checkpoint, damaged byte by byte.
    #[test]
    fn checkpoints_damaged(muts in byte_mutations()) {
        common::one_thread();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("last.ckpt");
        std::fs::write(&path, mutate(checkpoint_bytes(), &muts)).unwrap();
        judge("last.ckpt", move || resume(&path)).map_err(TestCaseError::fail)?;
    }

    /// Whole archives that say the wrong things: a mutated progress
    /// record, weights of the wrong shape or kind, weights missing.
    #[test]
    fn checkpoints_that_lie(
        muts in mutations(),
        drop_every in 0..6usize,
        reshape in any::<bool>(),
        as_int in any::<bool>(),
    ) {
        common::one_thread();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("last.ckpt");
        let json = serde_json::to_vec(&Progress { step: 7, ..Progress::default() }).unwrap();
        let mut named: Vec<(String, Tensor)> = Vec::new();
        let vars: std::collections::BTreeMap<String, Tensor> =
            tiny().vs.variables().into_iter().collect();
        for (k, (name, t)) in vars.into_iter().enumerate() {
            if drop_every > 0 && k % (drop_every * 7) == 3 {
                continue;
            }
            let mut t = t.detach().copy();
            if reshape && k % 5 == 1 {
                t = t.flatten(0, -1);
            }
            if as_int && k % 3 == 0 {
                t = t.to_kind(Kind::Int64);
            }
            named.push((format!("model.{name}"), t));
        }
        named.push(("progress.json".into(), Tensor::from_slice(&mutate(&json, &muts))));
        checkpoint::save_tensors(&path, &named).unwrap();
        judge("last.ckpt", move || resume(&path)).map_err(TestCaseError::fail)?;
    }

    /// An embedding cache, damaged byte by byte or of the wrong shape.
    #[test]
    fn embedding_caches(muts in byte_mutations(), n in 0..4i64, narrow in any::<bool>()) {
        common::one_thread();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("0000-step10.ot");
        if narrow {
            let t = Tensor::ones([n, 3], (Kind::Float, Device::Cpu));
            checkpoint::save_tensors(&path, &[("p", &t), ("m", &t), ("i", &t), ("c", &t)]).unwrap();
        } else {
            cache(&path, n);
        }
        let bytes = mutate(&std::fs::read(&path).unwrap(), &muts);
        std::fs::write(&path, bytes).unwrap();
        judge("0000-step10.ot", move || agent::embed::read_cache(&path, 3).map(|_| ()))
            .map_err(TestCaseError::fail)?;
    }
}

#[test]
fn a_config_asking_for_a_huge_network_is_refused_at_its_line() {
    let cfg = TrainConfig::profile(Profile::Cpu, NetKind::Squeeze);
    let src = ron::ser::to_string_pretty(&cfg, ron::ser::PrettyConfig::default()).unwrap();
    let bad = src.replace("width: 0.25", "width: 1e6");
    assert_ne!(bad, src);
    let line = bad.lines().position(|l| l.contains("width:")).unwrap() + 1;
    let e = TrainConfig::from_ron(&bad, Path::new("run/config.ron"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("run/config.ron: line {line},")) && e.contains("width"),
        "{e}"
    );
}

#[test]
fn a_cache_of_the_right_size_reads_back_and_one_of_another_size_is_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.ot");
    cache(&path, 3);
    assert_eq!(
        agent::embed::read_cache(&path, 3).unwrap().unwrap().len(),
        3
    );
    assert!(agent::embed::read_cache(&path, 4).unwrap().is_none());
    // A cache written before the squeeze network's controls were kept is
    // recomputed too (the control mimic needs them).
    let t = |w| Tensor::ones([3, w], (Kind::Float, Device::Cpu));
    checkpoint::save_tensors(&path, &[("p", t(512)), ("m", t(128)), ("i", t(128))]).unwrap();
    assert!(agent::embed::read_cache(&path, 3).unwrap().is_none());
}
