//! The user's path through all three crates, in miniature: `sim` collects a
//! few minutes of expert driving, `agent` trains a tiny squeeze network on
//! it, and `bench` drives that run directory by its `squeeze:RUN` name in
//! lockstep through a suite, judges the episodes and tabulates them — the
//! same calls the three binaries make. Each crate's own tests check its
//! part in depth; this one checks that their files and types meet: the
//! collector's dataset is what the trainer reads, the trainer's run
//! directory is what the benchmark loads, and the run is reproducible.

use std::path::Path;

use agent::data::Dataset;
use agent::model::{Backbone, Depth};
use agent::train::{self, NetKind, Options, Profile, TrainConfig};
use bench::driver_spec::DriverSpec;
use bench::lockstep;
use bench::record::{self, Results};
use bench::runner::{self, Filter, Run};
use bench::suite::{Suite, Timeout};
use bench::table::{self, Score};
use sim::collect::{CollectConfig, Split, collect};

/// A few minutes of Town01 with light traffic.
fn collected(dir: &Path) -> Dataset {
    let cfg = CollectConfig {
        hours: 0.02,
        vehicles: (5, 5),
        pedestrians: (5, 5),
        episode_seconds: (30.0, 40.0),
        ..CollectConfig::paper(Split::Train)
    };
    collect(&cfg, dir, 2, &|_, _| {}).unwrap();
    Dataset::open(dir, None).unwrap()
}

/// A squeeze network at an eighth of the CPU profile's width, trained a few
/// steps: it need not drive well, only be a real run directory.
fn trained(ds: &Dataset, run: &Path) {
    let cfg = TrainConfig {
        backbone: Backbone {
            depth: Depth::ResNet18,
            width: 0.125,
            zero_residual: false,
        },
        batch: 8,
        max_steps: 20,
        val_every: 1_000_000,
        checkpoint_every: 1_000_000,
        log_every: 10,
        hours: None,
        ..TrainConfig::profile(Profile::Cpu, NetKind::Squeeze)
    };
    let opts = Options {
        device: tch::Device::Cpu,
        progress: false,
        stop_after: None,
    };
    train::train(&cfg, ds, None, None, run, &opts).unwrap();
}

/// NoCrash's Training × Empty routes 3 and 4 with a 6-second timeout, so a
/// network that has learned little still ends its episodes quickly.
fn short_suite() -> (Suite, Vec<runner::EpisodeSpec>) {
    let mut suite = Suite::named("nocrash").unwrap();
    suite.benchmark.timeout = Timeout {
        seconds_per_km: 0.0,
        plus_s: 6.0,
    };
    let filter = Filter {
        conditions: vec!["Training".into()],
        tasks: vec!["Empty".into()],
        routes: Some(3..5),
        ..Default::default()
    };
    let mut specs = runner::plan(&suite, &filter, 1, 0);
    specs.truncate(2);
    (suite, specs)
}

/// The records file of `specs` driven by `spec` in one lockstep batch.
fn driven(spec: &DriverSpec, suite: &Suite, specs: &[runner::EpisodeSpec], path: &Path) -> Vec<u8> {
    let results = Results::open(path).unwrap();
    let mut driver = spec.build_batched(2, 1, false).unwrap();
    let t = lockstep::run(&Run::new(specs, suite, &results, 2), 2, driver.as_mut()).unwrap();
    assert!(t.frames >= 2 * 50, "{} frames", t.frames);
    std::fs::read(path).unwrap()
}

#[test]
fn collected_data_trains_a_network_that_the_benchmark_drives_and_tabulates() {
    tch::set_num_threads(1);
    let tmp = tempfile::tempdir().unwrap();
    let ds = collected(&tmp.path().join("train"));
    assert!(ds.len() >= 600, "{} frames", ds.len());
    let run = tmp.path().join("squeeze");
    trained(&ds, &run);

    let spec: DriverSpec = format!("squeeze:{}", run.display()).parse().unwrap();
    spec.check().unwrap();
    let (suite, specs) = short_suite();
    let a = driven(&spec, &suite, &specs, &tmp.path().join("a.jsonl"));
    let b = driven(&spec, &suite, &specs, &tmp.path().join("b.jsonl"));
    assert_eq!(a, b, "the same run, suite and seeds gave other records");

    let recs = record::read(&tmp.path().join("a.jsonl")).unwrap();
    assert_eq!(recs.len(), 2);
    for r in &recs {
        assert!(r.time_s > 0.0 && r.time_s <= 6.5, "{r:?}");
        assert!(r.final_distance_m.is_finite() && r.initial_distance_m > 0.0);
    }
    let t = table::table(&suite, Score::NoCrash, &["Empty"], &[(spec.name(), recs)]);
    assert_eq!(t.rows.len(), 1);
    assert!(
        t.markdown(&[]).contains(&spec.name()),
        "{}",
        t.markdown(&[])
    );
}
