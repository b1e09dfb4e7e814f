//! Training end to end on small data: the loss falls, a killed run resumes
//! to the same weights, the mimic network trains against cached squeeze
//! embeddings, and bad inputs are named.

mod common;

use std::path::Path;

use agent::data::Dataset;
use agent::embed;
use agent::train::{self, MimicTargets, NetKind, Options, Pick, RunDir, metrics};
use common::{one_thread, tiny_config};
use tch::{Device, Kind};

fn opts(stop_after: Option<u64>) -> Options {
    Options {
        device: Device::Cpu,
        progress: false,
        stop_after,
    }
}

fn synthetic(dir: &Path) -> Dataset {
    agent::data::synthetic::write(dir, 2, 40, 7).unwrap();
    Dataset::open(dir, None).unwrap()
}

/// A tiny squeeze run of `steps` steps on `ds`, in `dir`.
fn squeeze_run(ds: &Dataset, dir: &Path, steps: u64) {
    train::train(
        &tiny_config(NetKind::Squeeze, 4, steps),
        ds,
        None,
        None,
        dir,
        &opts(None),
    )
    .unwrap();
}

/// The segmentation-and-intentions batch of frames `idx`.
fn squeeze_batch(ds: &Dataset, idx: &[usize]) -> agent::data::Batch {
    let mut readers = ds.readers().unwrap();
    let needs = agent::data::Needs {
        seg: true,
        rgb: false,
    };
    agent::data::loader::read_batch(ds, &mut readers, idx, needs).unwrap()
}

#[test]
fn checkpoint_round_trip_keeps_outputs_and_refuses_other_networks() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = synthetic(&tmp.path().join("data"));
    let run = tmp.path().join("run");
    train::train(
        &tiny_config(NetKind::Squeeze, 4, 3),
        &ds,
        None,
        None,
        &run,
        &opts(None),
    )
    .unwrap();
    let (cfg, a, p) = RunDir(run.clone())
        .load_model(Device::Cpu, Pick::Stale)
        .unwrap();
    let (_, b, _) = RunDir(run.clone())
        .load_model(Device::Cpu, Pick::Stale)
        .unwrap();
    assert_eq!(p.step, 3);
    let input = agent::speed::random_input(cfg.net.arch(), 2, Device::Cpu);
    let (oa, ob) = (
        a.net.forward_t(&input, false),
        b.net.forward_t(&input, false),
    );
    assert!(oa.branches.equal(&ob.branches));

    // The same run directory with other settings is refused, by name.
    let mut other = tiny_config(NetKind::Squeeze, 8, 3);
    other.lr = 5e-4;
    let e = train::train(&other, &ds, None, None, &run, &opts(None)).unwrap_err();
    assert!(e.to_string().contains("config.ron"), "{e}");

    // A mimic network cannot load squeeze weights.
    let ck = agent::checkpoint::load(&RunDir(run.clone()).last()).unwrap();
    let mut mimic = agent::model::Model::new(
        common::tiny_model(agent::model::Arch::Mimic),
        Device::Cpu,
        0,
    );
    let e = ck.restore_model(&mut mimic).unwrap_err();
    assert!(e.to_string().contains("last.ckpt"), "{e}");

    // A damaged checkpoint is named.
    let bad = tmp.path().join("bad.ckpt");
    std::fs::write(&bad, b"not a checkpoint").unwrap();
    let e = agent::checkpoint::load(&bad).unwrap_err();
    assert!(e.to_string().contains("bad.ckpt"), "{e}");
    let e = agent::checkpoint::load(&tmp.path().join("missing.ckpt")).unwrap_err();
    assert!(e.to_string().contains("no such checkpoint"), "{e}");
}

/// Regression (embeddings that fragmented the heap): the embeddings are now
/// written into rows allocated up front, batch by batch, instead of kept
/// as per-batch tensors and joined at the end (which grew resident memory
/// to 8.8 GB over the 10-hour set). Every row, the last partial batch's
/// too, must still be its frame's forward pass.
#[test]
fn embeddings_fill_their_rows_batch_by_batch_up_to_a_partial_last_batch() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = synthetic(&tmp.path().join("data"));
    let sq = tmp.path().join("squeeze");
    squeeze_run(&ds, &sq, 1);
    let (_, model, _) = RunDir(sq).load_model(Device::Cpu, Pick::Stale).unwrap();
    // 80 frames in batches of 3: the last holds 2.
    assert_eq!(ds.len() % 3, 2);
    let e = embed::compute(&model, &ds, 3, Device::Cpu, false).unwrap();
    let all: Vec<usize> = (0..ds.len()).collect();
    let b = squeeze_batch(&ds, &all);
    let out = tch::no_grad(|| model.net.forward_t(&b.to_device(Device::Cpu).0, false));
    let close = |a: &tch::Tensor, b: &tch::Tensor| a.allclose(b, 1e-5, 1e-5, false);
    assert!(close(&out.p, &e.p) && close(&out.m, &e.m) && close(&out.i, &e.i));
    assert!(close(&out.branches, e.c.as_ref().unwrap()));
    // No row was left at its initial zeros.
    assert_eq!(
        i64::try_from(
            e.p.abs()
                .sum_dim_intlist(1, false, Kind::Float)
                .eq(0.0)
                .sum(Kind::Int64)
        )
        .unwrap(),
        0
    );
}

#[test]
fn the_mimic_network_trains_against_cached_squeeze_embeddings() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = synthetic(&tmp.path().join("data"));
    let sq = tmp.path().join("squeeze");
    squeeze_run(&ds, &sq, 4);
    // While another process computes this cache, a second one is refused
    // by name rather than racing it.
    let cache = embed::cache_path(&sq, &ds, 4);
    let held = sim::lock::OutputLock::file(&cache, "another agent embed").unwrap();
    let refused = embed::cached(&sq, Pick::Stale, &ds, Device::Cpu, false).unwrap_err();
    assert!(
        refused.to_string().contains("another agent embed"),
        "{refused}"
    );
    drop(held);
    let e = embed::cached(&sq, Pick::Stale, &ds, Device::Cpu, false).unwrap();
    assert_eq!(e.len(), ds.len());
    assert_eq!(e.p.size(), [ds.len() as i64, 512]);
    assert!(cache.exists(), "{}", cache.display());
    // Read back from the cache: the same numbers.
    let again = embed::cached(&sq, Pick::Stale, &ds, Device::Cpu, false).unwrap();
    assert!(again.p.equal(&e.p) && again.i.equal(&e.i));
    // The targets of the squeeze network's own frames match its forward.
    let (_, model, _) = RunDir(sq.clone())
        .load_model(Device::Cpu, Pick::Stale)
        .unwrap();
    let b = squeeze_batch(&ds, &[5, 17]);
    let out = tch::no_grad(|| model.net.forward_t(&b.to_device(Device::Cpu).0, false));
    let sel = e.select(&b.index_tensor(), Device::Cpu);
    assert!(out.p.allclose(&sel.p, 1e-5, 1e-5, false));

    let targets = MimicTargets {
        train: e,
        val: None,
    };
    let mimic = tmp.path().join("mimic");
    let s = train::train(
        &tiny_config(NetKind::Mimic, 4, 4),
        &ds,
        None,
        Some(&targets),
        &mimic,
        &opts(None),
    )
    .unwrap();
    assert_eq!(s.steps, 4);
    let recs = metrics::read(&RunDir(mimic).metrics()).unwrap();
    assert!(
        recs.iter()
            .any(|r| matches!(r, metrics::Record::Train { mimic, .. } if *mimic > 0.0))
    );

    // Without targets the mimic network refuses to train; SAM-NM needs none.
    let e = train::train(
        &tiny_config(NetKind::Mimic, 4, 2),
        &ds,
        None,
        None,
        &tmp.path().join("x"),
        &opts(None),
    )
    .unwrap_err();
    assert!(e.to_string().contains("embeddings"), "{e}");
    train::train(
        &tiny_config(NetKind::SamNm, 4, 2),
        &ds,
        None,
        None,
        &tmp.path().join("nm"),
        &opts(None),
    )
    .unwrap();
}

#[test]
fn validation_keeps_the_best_and_the_stale_weights_and_stops_early() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = synthetic(&tmp.path().join("data"));
    let val = synthetic(&tmp.path().join("val"));
    let mut cfg = tiny_config(NetKind::Squeeze, 4, 400);
    cfg.val_every = 2;
    cfg.val_frames = 8;
    cfg.early_stop_rounds = 3;
    cfg.lr = 0.05; // far too high: validation soon stops improving
    let run = tmp.path().join("run");
    let s = train::train(&cfg, &ds, Some(&val), None, &run, &opts(None)).unwrap();
    assert!(s.stopped, "{s:?}");
    assert!(s.steps < 400);
    let (best_step, best) = s.best.unwrap();
    let recs = metrics::read(&RunDir(run.clone()).metrics()).unwrap();
    let vals: Vec<(u64, f64)> = recs
        .iter()
        .filter_map(|r| match r {
            metrics::Record::Val { step, loss, .. } => Some((*step, *loss)),
            _ => None,
        })
        .collect();
    let min = vals.iter().map(|v| v.1).fold(f64::INFINITY, f64::min);
    assert_eq!(best, min);
    let dir = RunDir(run);
    let (_, _, p) = dir.load_model(Device::Cpu, Pick::Best).unwrap();
    assert_eq!(
        p.step, best_step,
        "best.ckpt holds the best validation's weights"
    );
    // The default is where early stopping fired: the last validation.
    let (_, _, p) = dir.load_model(Device::Cpu, Pick::Stale).unwrap();
    assert_eq!(p.step, s.steps, "stale.ckpt holds the stopping round's");
    assert_eq!(Some(p.step), vals.last().map(|v| v.0));
    assert!(dir.stale().exists());
}

#[test]
fn bad_datasets_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let e = Dataset::open(tmp.path(), None).unwrap_err();
    assert!(e.to_string().contains("no frames"), "{e}");
    let dir = tmp.path().join("d");
    agent::data::synthetic::write(&dir, 1, 5, 1).unwrap();
    let f = sim::dataset::episode_path(&dir, 0);
    let bytes = std::fs::read(&f).unwrap();
    std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
    let e = Dataset::open(&dir, None).unwrap_err();
    assert!(e.to_string().contains("episode_00000"), "{e}");
    assert!(e.to_string().contains("truncated"), "{e}");
}

#[test]
fn hours_limit_takes_whole_episodes_in_order() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("d");
    agent::data::synthetic::write(&dir, 3, 30, 1).unwrap();
    let all = Dataset::open(&dir, None).unwrap();
    assert_eq!(all.len(), 90);
    let some = Dataset::open(&dir, Some(45.0 / 36_000.0)).unwrap();
    assert_eq!(some.len(), 45);
    assert_eq!(some.frames[44], (1, 14));
    assert_ne!(all.fingerprint(), some.fingerprint());
    let b = agent::data::loader::read_batch(
        &all,
        &mut all.readers().unwrap(),
        &[0, 89],
        agent::data::Needs {
            seg: true,
            rgb: true,
        },
    )
    .unwrap();
    assert_eq!(b.seg.len(), 2 * 88 * 200);
    assert_eq!(b.rgb.len(), 2 * 88 * 200 * 3);
    let (input, t) = b.to_device(Device::Cpu);
    assert_eq!(input.rgb.unwrap().size(), [2, 3, 88, 200]);
    assert_eq!(t.branch.kind(), Kind::Int64);
}

#[test]
fn a_shipped_network_is_the_run_without_its_optimizer() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = synthetic(&tmp.path().join("data"));
    let val = synthetic(&tmp.path().join("val"));
    let mut cfg = tiny_config(NetKind::Squeeze, 4, 6);
    cfg.val_every = 3;
    cfg.val_frames = 8;
    let run = tmp.path().join("run");
    train::train(&cfg, &ds, Some(&val), None, &run, &opts(None)).unwrap();
    let out = tmp.path().join("models").join("squeeze-tiny");
    // Six steps without early stopping: not the seven asked for, so refused
    // before anything is written.
    let early = agent::ship::ship(&run, Pick::Best, &out, &[], Some(7)).unwrap_err();
    assert!(
        matches!(
            early,
            agent::Error::Unfinished {
                step: 6,
                min_step: 7,
                ..
            }
        ),
        "{early}"
    );
    assert!(!out.exists());
    let p = agent::ship::ship(&run, Pick::Best, &out, &["a note".into()], Some(6)).unwrap();
    assert_eq!(p.checkpoint, Pick::Best);
    assert!(p.validation.is_some() && p.validations.len() == 2);
    assert_eq!(p.notes, ["a note"]);
    // Weights only: smaller than the run's last checkpoint (Adam's moments).
    let size = |f: &Path| std::fs::metadata(f).unwrap().len();
    let shipped = RunDir(out.clone());
    assert!(size(&shipped.stale()) * 2 < size(&RunDir(run.clone()).last()));
    // It loads as a run and gives the same outputs as the checkpoint shipped.
    let (_, a, pa) = RunDir(run).load_model(Device::Cpu, Pick::Best).unwrap();
    let (_, b, pb) = shipped.load_model(Device::Cpu, Pick::Stale).unwrap();
    assert_eq!(pa.step, pb.step);
    let input = agent::speed::random_input(cfg.net.arch(), 2, Device::Cpu);
    assert!(
        a.net
            .forward_t(&input, false)
            .branches
            .equal(&b.net.forward_t(&input, false).branches)
    );
    let text = std::fs::read_to_string(out.join("provenance.ron")).unwrap();
    assert!(text.contains("a note"), "{text}");
}

/// CILRS (one RGB ResNet, speed input and speed prediction, no side
/// tasks) learns, round-trips through its checkpoint, is refused by a
/// mimic network's variables, and needs no embeddings.
#[test]
fn cilrs_trains_round_trips_and_is_its_own_network() {
    one_thread();
    let tmp = tempfile::tempdir().unwrap();
    let ds = synthetic(&tmp.path().join("data"));
    let run = tmp.path().join("cilrs");
    let mut cfg = tiny_config(NetKind::Cilrs, 8, 60);
    cfg.log_every = 10;
    train::train(&cfg, &ds, None, None, &run, &opts(None)).unwrap();
    let losses = common::train_losses(&run);
    assert_eq!(losses.len(), 6);
    assert!(
        losses[5] < 0.8 * losses[0],
        "CILRS loss did not fall: {losses:?}"
    );
    let (loaded, model, _) = RunDir(run.clone())
        .load_model(Device::Cpu, Pick::Last)
        .unwrap();
    assert_eq!(loaded.net, NetKind::Cilrs);
    assert_eq!(model.net.config().arch, agent::model::Arch::Single);
    let ck = agent::checkpoint::load(&RunDir(run.clone()).last()).unwrap();
    let mut mimic = agent::model::Model::new(
        common::tiny_model(agent::model::Arch::Mimic),
        Device::Cpu,
        0,
    );
    assert!(ck.restore_model(&mut mimic).is_err());
    // Half the mimic architecture's backbones: fewer parameters.
    assert!(model.parameters() < mimic.parameters());
}
