//! The runner in closed loop with the expert: episodes are reproducible,
//! a killed run resumes without re-running what is done, and the tables
//! are computed as the paper computes them.

use bench::driver_spec::DriverSpec;
use bench::judge::{Counts, End};
use bench::pairs::{self, Side};
use bench::record::{self, EpisodeKey, EpisodeRecord, EpisodeSpec, Results};
use bench::runner::{self, Filter, Run, Underway};
use bench::suite::Suite;
use bench::table::{self, Score};
use std::sync::Mutex;

fn quick() -> (Suite, Vec<runner::EpisodeSpec>) {
    let suite = Suite::named("nocrash").unwrap();
    let filter = Filter {
        conditions: vec!["Training".into()],
        tasks: vec!["Empty".into()],
        routes: Some(3..5),
        ..Default::default()
    };
    let mut specs = runner::plan(&suite, &filter, 1, 0);
    specs.truncate(3);
    (suite, specs)
}

#[test]
fn the_expert_runs_episodes_reproducibly_and_a_killed_run_resumes() {
    let (suite, specs) = quick();
    assert_eq!(specs.len(), 3);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("episodes.jsonl");
    let make = || DriverSpec::Expert.build(1);
    // Runs what `results` lacks on 2 workers; how many episodes ran. What
    // each worker reports of its episode under way is kept.
    let reported: Mutex<Vec<(EpisodeKey, f64)>> = Mutex::default();
    let on_underway = |u: &[Underway<'_>]| {
        let mut seen = reported.lock().unwrap();
        seen.extend(u.iter().map(|e| (e.key.clone(), e.time_s)));
    };
    let run = |results: &Results| {
        let run = Run::new(&specs, &suite, results, 2).on_underway(&on_underway);
        runner::run(&run, &make).unwrap()
    };
    let results = Results::open(&path).unwrap();
    assert_eq!(run(&results), 3);
    drop(results);
    let first = record::read(&path).unwrap();
    assert_eq!(first.len(), 3);
    let reported = std::mem::take(&mut *reported.lock().unwrap());
    for r in &first {
        assert!(
            r.route_m > 50.0 && r.time_s > 5.0 && r.driven_km > 0.03,
            "{r:?}"
        );
        assert!((r.timeout_s - (0.72 * r.route_m + 20.0)).abs() < 1e-6);
        // The meter heard of the episode while it ran, every 5 simulated
        // seconds, not only when it ended.
        let times: Vec<f64> = (reported.iter())
            .filter(|(k, _)| *k == r.spec.key)
            .map(|&(_, t)| t)
            .collect();
        let every = bench::episode::REPORT_EVERY_S;
        // One report per 5 s begun before the last frame (one fewer where
        // the episode ended on a multiple of 5 s).
        let whole = (r.time_s / every).floor() as usize;
        assert!(
            times.len() == whole || times.len() + 1 == whole,
            "{times:?} of {r:?}"
        );
        for (i, t) in times.iter().enumerate() {
            assert!(*t >= every * (i + 1) as f64 && *t < r.time_s, "{times:?}");
        }
    }
    assert!(
        first.iter().any(|r| r.success),
        "the expert reached no goal: {first:?}"
    );

    // A kill mid-write: the last line is cut in half.
    let text = std::fs::read_to_string(&path).unwrap();
    let cut = text.len() - text.lines().last().unwrap().len() / 2 - 1;
    std::fs::write(&path, &text[..cut]).unwrap();
    let results = Results::open(&path).unwrap();
    assert_eq!(results.records.len(), 2);
    // Resuming runs only the lost episode, and it comes out the same.
    assert_eq!(run(&results), 1);
    drop(results);
    let mut again = record::read(&path).unwrap();
    let mut first = first;
    let by_key = |a: &EpisodeRecord, b: &EpisodeRecord| a.spec.key.cmp(&b.spec.key);
    again.sort_by(by_key);
    first.sort_by(by_key);
    assert_eq!(again, first);
    // Nothing left to do.
    let results = Results::open(&path).unwrap();
    assert_eq!(run(&results), 0);
}

#[test]
fn a_damaged_middle_line_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("episodes.jsonl");
    std::fs::write(&path, "{\"nonsense\": 1}\n{}\n").unwrap();
    let e = Results::open(&path).unwrap_err().to_string();
    assert!(e.contains("episodes.jsonl:1"), "{e}");
}

fn rec(
    condition: &str,
    task: &str,
    rep: u32,
    pose: usize,
    success: bool,
    counts: Counts,
) -> EpisodeRecord {
    EpisodeRecord {
        spec: EpisodeSpec {
            key: EpisodeKey {
                condition: condition.into(),
                task: task.into(),
                weather: 1,
                pose,
                rep,
            },
            town: "Town01".into(),
            start: 0,
            goal: 1,
            vehicles: 0,
            pedestrians: 0,
            seed: 0,
        },
        end: if success { End::Success } else { End::Timeout },
        success,
        route_m: 100.0,
        timeout_s: 92.0,
        time_s: 30.0,
        initial_distance_m: 90.0,
        final_distance_m: 1.0,
        driven_km: 0.1,
        counts,
        intensity: Default::default(),
    }
}

#[test]
fn table_numbers_on_a_hand_made_results_file() {
    let suite = Suite::named("nocrash").unwrap();
    let red = Counts {
        red_lights: 1,
        ..Default::default()
    };
    let lane = Counts {
        otherlane: 1,
        ..Default::default()
    };
    let none = Counts::default();
    // Training/Empty: rep 0 → 3 of 4 succeed (75 %), rep 1 → 2 of 4 (50 %).
    let mut recs = vec![
        rec("Training", "Empty", 0, 0, true, none),
        rec("Training", "Empty", 0, 1, true, red),
        rec("Training", "Empty", 0, 2, true, lane),
        rec("Training", "Empty", 0, 3, false, none),
        rec("Training", "Empty", 1, 0, true, none),
        rec("Training", "Empty", 1, 1, true, none),
        rec("Training", "Empty", 1, 2, false, none),
        rec("Training", "Empty", 1, 3, false, none),
    ];
    // New town/Dense, one rep: 1 of 2.
    recs.push(rec("New town", "Dense", 0, 0, true, none));
    recs.push(rec("New town", "Dense", 0, 1, false, none));
    let runs = vec![("hand".to_string(), recs.clone())];
    let t = table::table(&suite, Score::NoCrash, &[], &runs);
    assert_eq!(t.columns.len(), 12);
    let cell = t.rows[0].cells[0].unwrap();
    assert_eq!(cell.mean, 62.5);
    // Sample std of (75, 50): 17.68.
    assert!((cell.std.unwrap() - 17.677_669).abs() < 1e-5);
    assert_eq!(cell.episodes, 8);
    let dense = t.rows[0].cells[8].unwrap();
    assert_eq!((dense.mean, dense.std), (50.0, None));
    assert!(t.rows[0].cells[1].is_none());
    // No repetition has every cell: no Mean.
    assert!(t.rows[0].mean.is_none());
    // Traffic-light: the red crossing fails pose 1 of rep 0 → 50 %, 50 %.
    let tl = table::table(&suite, Score::TrafficLight, &["Empty"], &runs);
    assert_eq!(tl.columns.len(), 4);
    assert_eq!(tl.rows[0].cells[0].unwrap().mean, 50.0);
    // Traffic-school: the lane infraction fails one more → 25 %, 50 %.
    let ts = table::table(&suite, Score::TrafficSchool, &[], &runs);
    assert_eq!(ts.rows[0].cells[0].unwrap().mean, 37.5);
    let md = t.markdown(&[]);
    assert!(md.contains("| hand | 62 ± 18 |"), "{md}");
    assert!(t.csv().contains("hand,Training,Empty,62.50,17.68,2,8"));
    // km per infraction: 1 km in all, one red light, one lane infraction.
    let km = table::km_per_infraction(&recs);
    let red_row = km.iter().find(|r| r.0 == "red light").unwrap();
    assert!((red_row.1 - 1.0).abs() < 1e-9 && red_row.2 == 1);
}

/// `r` on a route of its own: the town of its condition, and a start and
/// goal from its pose (`rec` gives every record the same).
fn routed(mut r: EpisodeRecord) -> EpisodeRecord {
    let new_town = r.spec.key.condition.starts_with("New town");
    r.spec.town = if new_town { "Town02" } else { "Town01" }.into();
    r.spec.start = 2 * r.spec.key.pose;
    r.spec.goal = 2 * r.spec.key.pose + 1;
    r
}

#[test]
fn pairs_count_episodes_by_outcome_and_match_repetitions_when_asked() {
    let suite = Suite::named("nocrash").unwrap();
    let none = Counts::default();
    let red = Counts {
        red_lights: 1,
        ..Default::default()
    };
    let weather = |w, mut r: EpisodeRecord| {
        r.spec.key.weather = w;
        r
    };
    // A: Training/Empty poses 0-3, rep 0: pass, pass (red), fail, fail;
    // New weather/Empty pose 1 fails; New town/Dense pose 0 passes.
    let a: Vec<EpisodeRecord> = [
        rec("Training", "Empty", 0, 0, true, none),
        rec("Training", "Empty", 0, 1, true, red),
        rec("Training", "Empty", 0, 2, false, none),
        rec("Training", "Empty", 0, 3, false, none),
        weather(10, rec("New weather", "Empty", 0, 1, false, none)),
        rec("New town", "Dense", 0, 0, true, none),
    ]
    .into_iter()
    .map(routed)
    .collect();
    // B: the same keys but Training pose 3: pass, fail, pass, pass, fail;
    // pose 3 in rep 1 only, and pose 2 once more in another weather.
    let mut b: Vec<EpisodeRecord> = [
        rec("Training", "Empty", 0, 0, true, none),
        rec("Training", "Empty", 0, 1, false, none),
        rec("Training", "Empty", 0, 2, true, none),
        weather(10, rec("New weather", "Empty", 0, 1, true, none)),
        rec("New town", "Dense", 0, 0, false, none),
        rec("Training", "Empty", 1, 3, true, none),
        weather(3, rec("Training", "Empty", 0, 2, true, none)),
    ]
    .into_iter()
    .map(routed)
    .collect();
    fn all(records: &[EpisodeRecord]) -> Side<'_> {
        Side { records, rep: None }
    }
    fn rep(records: &[EpisodeRecord], rep: u32) -> Side<'_> {
        Side {
            records,
            rep: Some(rep),
        }
    }
    let p = pairs::pair(&suite, Score::NoCrash, &[], all(&a), all(&b));
    let t = p.total;
    assert_eq!((t.both, t.only_a, t.only_b, t.neither), (1, 2, 2, 0));
    assert_eq!((p.unmatched_a, p.unmatched_b, p.other_seed), (1, 2, 0));
    assert!(p.total.ln_p_value().abs() < 1e-12, "an even split: p = 1");
    // Routes: Town01 pose 0 even (both pass), pose 1 even (A ahead in
    // Training, B in New weather: they cancel), pose 2 leans B, Town02
    // pose 0 leans A.
    let r = p.routes;
    assert_eq!((r.a_ahead, r.b_ahead, r.even), (1, 1, 2));
    // Columns in the suite's order.
    let names: Vec<&str> = p.columns.iter().map(|c| c.0.0.as_str()).collect();
    assert_eq!(names, ["Training", "New weather", "New town"]);
    assert_eq!(p.columns[2].1.only_a, 1);
    // Traffic-light fails A's red crossing (pose 1 then passes neither),
    // and keeps the Empty task alone.
    let tl = pairs::pair(&suite, Score::TrafficLight, &["Empty"], all(&a), all(&b));
    let t = tl.total;
    assert_eq!((t.both, t.only_a, t.only_b, t.neither), (1, 0, 2, 1));
    // Runs with other traffic seeds do not pair.
    b[0].spec.seed = 7;
    let seeds = pairs::pair(&suite, Score::NoCrash, &[], all(&a), all(&b));
    assert_eq!((seeds.total.pairs(), seeds.other_seed), (4, 1));
    assert!(seeds.markdown("a", "b").contains("not the traffic seed"));
    b[0].spec.seed = 0;
    // Rep 0 of A against rep 1 of B: matched on everything but the rep.
    let reps = pairs::pair(&suite, Score::NoCrash, &[], rep(&a, 0), rep(&b, 1));
    assert_eq!(reps.total.pairs(), 1);
    assert_eq!(reps.total.only_b, 1);
    // A repetition on one side only holds for both: rep 0 of each.
    let one = pairs::pair(&suite, Score::NoCrash, &[], rep(&a, 0), all(&b));
    assert_eq!(one.total, p.total);
    let md = p.markdown("a", "b");
    assert!(
        md.contains("| Training | Empty | 3 | 1 | 1 | 1 | 0 |"),
        "{md}"
    );
    assert!(md.contains("no partner"), "{md}");
}

/// Two results folders, compared as `bench compare` and
/// `samdrive.bench.compare` do: each score with pairs, the sides named by
/// their folders, and errors naming the folder that cannot be compared.
#[test]
fn folders_compare_under_each_score_and_name_what_cannot_be_compared() {
    use bench::comparison::{self, CompareError, Request};
    let tmp = tempfile::tempdir().unwrap();
    let write = |name: &str, recs: &[EpisodeRecord]| {
        let dir = tmp.path().join(name);
        let out = Results::open(&dir.join("episodes.jsonl")).unwrap();
        for r in recs {
            out.append(r).unwrap();
        }
        dir
    };
    let none = Counts::default();
    let red = Counts {
        red_lights: 1,
        ..Default::default()
    };
    let a = write(
        "a",
        &[
            rec("Training", "Empty", 0, 0, true, red),
            rec("Training", "Dense", 0, 0, true, none),
            rec("Training", "Empty", 1, 0, true, none),
        ],
    );
    let b = write(
        "b",
        &[
            rec("Training", "Empty", 0, 0, false, none),
            rec("Training", "Dense", 0, 0, true, none),
        ],
    );
    let req = |a, b, reps, scores| Request {
        a,
        b,
        reps,
        scores,
        suite: "nocrash",
    };
    let c = comparison::compare(&req(&a, &b, None, &[])).unwrap();
    let scores: Vec<Score> = c.pairings.iter().map(|p| p.score).collect();
    assert_eq!(
        scores,
        [Score::NoCrash, Score::TrafficLight, Score::TrafficSchool]
    );
    assert_eq!((c.a.as_str(), c.b.as_str()), ("a", "b"));
    let nc = c.pairings[0].total;
    assert_eq!((nc.both, nc.only_a, nc.pairs()), (1, 1, 2));
    // Traffic-light: Empty alone, where A ran the red light.
    let tl = c.pairings[1].total;
    assert_eq!((tl.pairs(), tl.neither), (1, 1));
    assert!(c.markdown().contains("A = a, B = b"));
    // Rep 1 of A against rep 0 of B: named, and paired on the route.
    let r = comparison::compare(&req(&a, &b, Some((1, 0)), &[Score::NoCrash])).unwrap();
    assert_eq!(r.a, "a (rep 1)");
    assert_eq!(r.pairings[0].total.only_a, 1);
    // A repetition B lacks: nothing pairs, and the error says so.
    let e = comparison::compare(&req(&a, &b, Some((0, 1)), &[])).unwrap_err();
    assert!(matches!(e, CompareError::NoPairs { .. }), "{e}");
    assert!(
        e.to_string().contains("no episode of one has a partner"),
        "{e}"
    );
    // An empty folder is named.
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = comparison::compare(&req(&a, &empty, None, &[])).unwrap_err();
    assert!(
        e.to_string().starts_with(&format!("{}:", empty.display())),
        "{e}"
    );
}

/// `bench compare --maps`: one map per score and town, in score then town
/// order, the routes drawn in the colour of the side ahead on them and
/// nothing in the other side's colour below the legend when that side
/// leads nowhere; a route that cannot be drawn is named and writes
/// nothing.
#[test]
fn lead_maps_colour_each_route_by_the_side_ahead() {
    use bench::comparison::{self, CompareError, Request};
    use bench::lead_map::{A_AHEAD, B_AHEAD, header_px};
    let tmp = tempfile::tempdir().unwrap();
    let in_town02 = |mut r: EpisodeRecord| {
        r.spec.key.condition = "New town".into();
        r.spec.town = "Town02".into();
        r
    };
    let write = |name: &str, recs: Vec<EpisodeRecord>| {
        let dir = tmp.path().join(name);
        let out = Results::open(&dir.join("episodes.jsonl")).unwrap();
        for r in &recs {
            out.append(r).unwrap();
        }
        dir
    };
    let episodes = |success: bool| {
        let r = rec("Training", "Empty", 0, 0, success, Counts::default());
        vec![r.clone(), in_town02(r)]
    };
    let (good, bad) = (write("good", episodes(true)), write("bad", episodes(false)));
    let req = |a, b| Request {
        a,
        b,
        reps: None,
        scores: &[Score::NoCrash, Score::TrafficSchool],
        suite: "nocrash",
    };
    // Pixels of `color` below the town's name and the legend.
    let count = |path: &std::path::Path, color: [u8; 3]| {
        let img = image::open(path).unwrap().to_rgb8();
        img.enumerate_pixels()
            .filter(|(_, y, p)| *y >= header_px() && p.0 == color)
            .count()
    };
    for (a, b, ahead, behind) in [
        (&good, &bad, A_AHEAD, B_AHEAD),
        (&bad, &good, B_AHEAD, A_AHEAD),
    ] {
        let c = comparison::compare(&req(a, b)).unwrap();
        let lead = &c.pairings[0].route_leads;
        assert_eq!(lead.len(), 2);
        assert_eq!(lead[0].lead(), if ahead == A_AHEAD { 1 } else { -1 });
        let dir = tmp.path().join(format!("maps-{}", c.a));
        let written = c.write_maps(&dir).unwrap();
        let names = [
            "no-crash-Town01",
            "no-crash-Town02",
            "traffic-school-Town01",
            "traffic-school-Town02",
        ];
        assert_eq!(written, names.map(|n| dir.join(format!("{n}.png"))));
        for path in &written {
            let (on, off) = (count(path, ahead), count(path, behind));
            assert!(
                on > 100,
                "{}: {on} pixels of the leader's colour",
                path.display()
            );
            assert_eq!(
                off,
                0,
                "{}: pixels of the other side's colour",
                path.display()
            );
        }
    }
    // A goal the town does not have (routes are drawn from A's records):
    // named, and no map written.
    let mut lost = episodes(false);
    lost[1].spec.goal = 100_000;
    let lost = write("lost", lost);
    let c = comparison::compare(&req(&lost, &good)).unwrap();
    let dir = tmp.path().join("maps-lost");
    let e = c.write_maps(&dir).unwrap_err();
    assert!(matches!(e, CompareError::Map(_)), "{e}");
    assert!(e.to_string().contains("to 100000"), "{e}");
    assert!(!dir.exists());
}

#[test]
fn the_mean_column_averages_cells_per_repetition() {
    let mut suite = Suite::named("nocrash").unwrap();
    suite.benchmark.conditions.truncate(1);
    suite.benchmark.tasks.truncate(2);
    let none = Counts::default();
    let recs = vec![
        rec("Training", "Empty", 0, 0, true, none),
        rec("Training", "Regular", 0, 0, false, none),
        rec("Training", "Empty", 1, 0, true, none),
        rec("Training", "Regular", 1, 0, true, none),
    ];
    let t = table::table(&suite, Score::NoCrash, &[], &[("x".into(), recs)]);
    let m = t.rows[0].mean.unwrap();
    // Rep 0: (100 + 0) / 2 = 50; rep 1: 100 → 75 ± 35.36.
    assert_eq!(m.mean, 75.0);
    assert!((m.std.unwrap() - 35.355_339).abs() < 1e-5);
}

#[test]
fn suites_are_checked_with_file_and_place() {
    let p = std::path::Path::new("my_suite.ron");
    let e = Suite::parse("(name: \"x\", poses: {}, benchmark: (", p)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("my_suite.ron:1:"), "{e}");
    let src = std::fs::read_to_string(sim::assets::suite_path("nocrash"))
        .unwrap()
        .replace("weathers: [10, 14]", "weathers: [10, 15]");
    let e = Suite::parse(&src, p).unwrap_err().to_string();
    assert!(e.contains("CARLA ids 1..14"), "{e}");
    let src = std::fs::read_to_string(sim::assets::suite_path("nocrash"))
        .unwrap()
        .replacen("poses: \"navigation\"", "poses: \"navigashun\"", 1);
    let e = Suite::parse(&src, p).unwrap_err().to_string();
    assert!(e.contains("no pose list 'navigashun'"), "{e}");
    // Both shipped suites load, with the protocol's episode counts.
    let nc = Suite::named("nocrash").unwrap();
    assert_eq!(runner::plan(&nc, &Filter::default(), 1, 0).len(), 900);
    let corl = Suite::named("corl2017").unwrap();
    assert_eq!(runner::plan(&corl, &Filter::default(), 1, 0).len(), 1200);
    // SAM's CoRL suites: navigation without and with traffic only,
    // 25 routes × (4 + 2 + 4 + 2 weathers) × 2, and half CARLA's speed.
    let sam = Suite::named("corl2017-sam").unwrap();
    assert_eq!(runner::plan(&sam, &Filter::default(), 1, 0).len(), 600);
    let km = 1.5;
    assert_eq!(sam.benchmark.timeout.seconds(km * 1000.0), 1090.0);
    assert_eq!(corl.benchmark.timeout.seconds(km * 1000.0), 550.0);
    assert!(!sam.benchmark.collisions_end_episode);
}

#[test]
fn driver_names_parse_and_bad_ones_are_explained() {
    assert_eq!("expert".parse::<DriverSpec>().unwrap(), DriverSpec::Expert);
    let d: DriverSpec = "mimic:runs/my run".parse().unwrap();
    assert_eq!(d.name(), "mimic-my_run");
    let e = "pilot".parse::<DriverSpec>().unwrap_err();
    assert!(e.contains("squeeze:RUN_DIR"), "{e}");
    let missing: DriverSpec = "squeeze:/nowhere/run".parse().unwrap();
    let e = missing.check().unwrap_err();
    assert!(e.contains("/nowhere/run"), "{e}");
    // The checkpoint: where early stopping fired unless told otherwise.
    let best: DriverSpec = "squeeze:runs/sq@best".parse().unwrap();
    assert_eq!(best.name(), "squeeze-sq-best");
    let stale: DriverSpec = "squeeze:runs/sq".parse().unwrap();
    assert_eq!(stale.name(), "squeeze-sq");
    // Every network kind of the comparison by name.
    for kind in ["cilrs", "control-mimic", "res-nm", "multi-task"] {
        let d: DriverSpec = format!("{kind}:runs/x").parse().unwrap();
        assert_eq!(d.name(), format!("{kind}-x"));
    }
    // Two-stage: a perception run and the squeeze run driving from it.
    let two: DriverSpec = "two-stage:runs/perc+runs/sq@best".parse().unwrap();
    assert_eq!(two.name(), "two-stage-perc-sq-best");
    let e = "two-stage:runs/perc".parse::<DriverSpec>().unwrap_err();
    assert!(e.contains("PERCEPTION_RUN+SQUEEZE_RUN"), "{e}");
    let e = "squeeze:runs/sq@newest".parse::<DriverSpec>().unwrap_err();
    assert!(e.contains("stale, best or last"), "{e}");
    // Shipped networks by name, filed under that name.
    let sam: DriverSpec = "sam".parse().unwrap();
    assert_eq!(sam.name(), "sam");
    match &sam {
        DriverSpec::Network { path, kind, .. } => {
            assert!(path.ends_with("models/sam-cpu"), "{}", path.display());
            assert_eq!(kind, "mimic");
        }
        DriverSpec::Expert => panic!("sam is a network"),
    }
}

/// Every driver `scripts/compare` and `scripts/ablate` score parses, and
/// every benchmark they call exists.
#[test]
fn the_scripts_drivers_and_benchmarks_are_known() {
    let mut drivers = 0;
    for script in ["compare", "ablate"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scripts")
            .join(script);
        let out = std::process::Command::new("bash")
            .arg(&path)
            .env("DRY", "1")
            .output()
            .unwrap();
        assert!(out.status.success());
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let Some(rest) = line.strip_prefix("target/release/bench ") else {
                continue;
            };
            let words: Vec<&str> = rest.split_whitespace().collect();
            assert!(
                [
                    "nocrash",
                    "traffic-light",
                    "traffic-school",
                    "corl2017-sam",
                    "report"
                ]
                .contains(&words[0]),
                "{line}"
            );
            if let Some(k) = words.iter().position(|w| *w == "--driver") {
                words[k + 1]
                    .parse::<DriverSpec>()
                    .unwrap_or_else(|e| panic!("{line}: {e}"));
                drivers += 1;
            }
        }
    }
    assert!(drivers > 40, "{drivers}");
}
