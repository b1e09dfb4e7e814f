//! Lockstep batches: the same episodes, the same records as one episode
//! per worker; reproducible; a killed run resumes.

use bench::driver_spec::DriverSpec;
use bench::lockstep;
use bench::record::{self, EpisodeRecord, Results};
use bench::runner::{self, Filter, Run};
use bench::suite::{Suite, Timeout};
use sim::driver::{Driver, EpisodeInfo, Observation, PerSlot};
use sim::expert::Expert;
use sim::world::Control;

fn specs(suite: &Suite, routes: std::ops::Range<usize>, n: usize) -> Vec<runner::EpisodeSpec> {
    let filter = Filter {
        conditions: vec!["Training".into()],
        tasks: vec!["Empty".into()],
        routes: Some(routes),
        ..Default::default()
    };
    let mut specs = runner::plan(suite, &filter, 1, 0);
    specs.truncate(n);
    specs
}

fn sorted(mut recs: Vec<EpisodeRecord>) -> Vec<EpisodeRecord> {
    recs.sort_by(|a, b| a.spec.key.cmp(&b.spec.key));
    recs
}

/// The records of `specs` run one episode per worker (2 workers) into
/// `dir`, sorted by key.
fn alone(
    specs: &[runner::EpisodeSpec],
    suite: &Suite,
    dir: &std::path::Path,
    make: &(dyn Fn() -> Result<Box<dyn Driver>, String> + Sync),
) -> Vec<EpisodeRecord> {
    let path = dir.join("alone.jsonl");
    let results = Results::open(&path).unwrap();
    runner::run(&Run::new(specs, suite, &results, 2), make).unwrap();
    sorted(record::read(&path).unwrap())
}

/// Runs `specs` in lockstep with one expert per slot into `path`.
fn expert_lockstep(
    specs: &[runner::EpisodeSpec],
    suite: &Suite,
    path: &std::path::Path,
    batch: usize,
) -> usize {
    let results = Results::open(path).unwrap();
    let mut driver = PerSlot::new(batch, Expert::default);
    let t = lockstep::run(&Run::new(specs, suite, &results, 2), batch, &mut driver).unwrap();
    let ran = record::read(path).unwrap().len() - (results.records.len());
    assert!(t.frames > 0 || ran == 0);
    ran
}

#[test]
fn lockstep_gives_the_records_of_one_episode_per_worker_and_resumes() {
    let suite = Suite::named("nocrash").unwrap();
    let specs = specs(&suite, 3..5, 3);
    let tmp = tempfile::tempdir().unwrap();

    let alone = alone(&specs, &suite, tmp.path(), &|| DriverSpec::Expert.build(1));

    let batched = tmp.path().join("batched.jsonl");
    expert_lockstep(&specs, &suite, &batched, 2);
    let first_bytes = std::fs::read(&batched).unwrap();
    let first = record::read(&batched).unwrap();
    assert_eq!(sorted(first.clone()), alone);

    // The same command again writes the same file, line for line.
    let again = tmp.path().join("again.jsonl");
    expert_lockstep(&specs, &suite, &again, 2);
    assert_eq!(std::fs::read(&again).unwrap(), first_bytes);

    // A kill mid-write: the last line cut in half; only that episode runs again.
    let text = String::from_utf8(first_bytes).unwrap();
    let cut = text.len() - text.lines().last().unwrap().len() / 2 - 1;
    std::fs::write(&batched, &text[..cut]).unwrap();
    assert_eq!(expert_lockstep(&specs, &suite, &batched, 2), 1);
    assert_eq!(sorted(record::read(&batched).unwrap()), alone);
    assert_eq!(expert_lockstep(&specs, &suite, &batched, 2), 0);
}

/// A driver that looks: it steers by the camera's mean colour and keeps
/// 5 m/s, so every episode's controls depend on its own frames — a frame
/// given to the wrong slot would change the records.
#[derive(Default)]
struct Looking;

impl Driver for Looking {
    fn reset(&mut self, _: &EpisodeInfo) {}

    fn act(&mut self, obs: &Observation, _: sim::Command) -> Control {
        let cam = obs.camera.expect("rendered");
        let mean = cam.rgb.iter().map(|&b| b as f64).sum::<f64>() / cam.rgb.len() as f64;
        Control {
            steer: (mean - 110.0) / 400.0,
            throttle: if obs.speed < 5.0 { 0.6 } else { 0.0 },
            brake: 0.0,
        }
    }

    fn needs_camera(&self) -> bool {
        true
    }
}

/// Short episodes: what is compared is every frame's control, not arrival.
fn short() -> Suite {
    let mut suite = Suite::named("nocrash").unwrap();
    suite.benchmark.timeout = Timeout {
        seconds_per_km: 0.0,
        plus_s: 8.0,
    };
    suite
}

#[test]
fn a_looking_driver_drives_each_episode_the_same_in_a_batch_and_alone() {
    let suite = short();
    let specs = specs(&suite, 0..1, 4);
    let tmp = tempfile::tempdir().unwrap();
    let alone = alone(&specs, &suite, tmp.path(), &|| {
        Ok(Box::new(Looking) as Box<dyn Driver>)
    });
    assert_eq!(alone.len(), 4);
    // Not all alike, or the comparison would prove little.
    assert!(
        alone
            .windows(2)
            .any(|w| w[0].final_distance_m != w[1].final_distance_m)
    );

    // All four side by side in a batch of 3 (so one waits for a free slot).
    let batched = tmp.path().join("batched.jsonl");
    let results = Results::open(&batched).unwrap();
    let mut driver = PerSlot::new(3, || Looking);
    lockstep::run(&Run::new(&specs, &suite, &results, 2), 3, &mut driver).unwrap();
    assert_eq!(sorted(record::read(&batched).unwrap()), alone);
}

/// A tiny untrained mimic network.
fn tiny_policy() -> agent::policy::Policy {
    use agent::model::{Backbone, Depth};
    use agent::train::{NetKind, Profile, TrainConfig};
    let mut config = TrainConfig::profile(Profile::Cpu, NetKind::SamNm);
    config.backbone = Backbone {
        depth: Depth::ResNet18,
        width: 0.125,
        zero_residual: false,
    };
    agent::policy::Policy::untrained(config, 7)
}

#[test]
fn a_network_in_lockstep_writes_the_same_results_twice() {
    let suite = short();
    let specs = specs(&suite, 0..3, 4);
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let path = tmp.path().join(name);
        let results = Results::open(&path).unwrap();
        let mut policy = tiny_policy();
        let t = lockstep::run(&Run::new(&specs, &suite, &results, 2), 3, &mut policy).unwrap();
        assert!(t.frames > 4 * 50, "{t:?}");
        std::fs::read(&path).unwrap()
    };
    let first = run("a.jsonl");
    assert_eq!(first.iter().filter(|&&b| b == b'\n').count(), 4);
    assert_eq!(run("b.jsonl"), first);
}

/// Both runners feed a run's progress meter: every episode counts what
/// it drove once, so the meter ends at the records' simulated time, and
/// its estimate of the whole comes down from the budget to that; both
/// report the episodes under way, not only as they end: the lockstep
/// runner every round, the one-episode runner every 5 simulated seconds
/// of each episode.
#[test]
fn progress_counts_what_each_episode_drove_once_in_both_runners() {
    use bench::progress::Progress;
    use bench::runner::Underway;
    use std::sync::atomic::{AtomicUsize, Ordering};

    let suite = Suite::named("nocrash").unwrap();
    let specs = specs(&suite, 3..5, 3);
    let tmp = tempfile::tempdir().unwrap();
    for batch in [1, 2] {
        let path = tmp.path().join(format!("batch{batch}.jsonl"));
        let results = Results::open(&path).unwrap();
        let run = Run::new(&specs, &suite, &results, 2);
        let budgets = run.budgets().unwrap();
        assert_eq!(budgets.len(), specs.len());
        let budget: f64 = budgets.iter().map(|(_, b)| b).sum();
        let progress = Progress::with_meter(meter::Meter::hidden(), budgets);
        let calls = AtomicUsize::new(0);
        let on_done = |r: &EpisodeRecord| progress.done(r);
        let on_underway = |u: &[Underway<'_>]| {
            calls.fetch_add(1, Ordering::Relaxed);
            progress.underway(u);
        };
        let run = run.on_done(&on_done).on_underway(&on_underway);
        if batch == 1 {
            runner::run(&run, &|| DriverSpec::Expert.build(1)).unwrap();
        } else {
            let mut driver = PerSlot::new(batch, Expert::default);
            lockstep::run(&run, batch, &mut driver).unwrap();
        }
        let recs = record::read(&path).unwrap();
        assert_eq!(recs.len(), 3);
        let timeouts: f64 = recs.iter().map(|r| r.timeout_s).sum();
        assert!((budget - timeouts).abs() < 1e-9, "{budget} vs {timeouts}");
        // Some episode ended well before its timeout, so the estimate had
        // to come down from the budget.
        assert!(recs.iter().any(|r| r.time_s < r.timeout_s - 10.0));
        let driven: f64 = recs.iter().map(|r| r.time_s).sum();
        let state = progress.state();
        assert!(
            (state.driven_s - driven).abs() < 1e-6,
            "batch {batch}: driven {} of {driven}",
            state.driven_s
        );
        assert!(
            (state.expected_s - driven).abs() < 1e-6,
            "batch {batch}: expected {} at the end, driven {driven}",
            state.expected_s
        );
        let successes = recs.iter().filter(|r| r.success).count();
        assert_eq!((state.episodes, state.successes), (3, successes));
        let calls = calls.into_inner();
        if batch == 1 {
            // One call per 5 s an episode began before its last frame.
            let every = bench::episode::REPORT_EVERY_S;
            let whole: usize = (recs.iter())
                .map(|r| (r.time_s / every).floor() as usize)
                .sum();
            assert!(
                calls <= whole && calls + recs.len() >= whole,
                "{calls} calls, {whole}"
            );
            assert!(calls > 10, "{calls} calls");
        } else {
            assert!(calls > 100, "{calls} calls");
        }
    }
}
