//! The collector and the dataset tools, run as a user runs them: collect,
//! verify, stats, export, a damaged file, and a collection killed mid-way.

use std::path::{Path, PathBuf};
use std::process::Command;

use sim::dataset::{self, EpisodeReader, stats};

fn sim(args: &[&str]) -> (bool, String, String) {
    run(env!("CARGO_BIN_EXE_sim"), args)
}

/// Runs `program` (lavapipe on one thread), returning success, stdout
/// and stderr.
fn run(program: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(program)
        .args(args)
        .env("LP_NUM_THREADS", "1")
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn collect_args<'a>(out: &'a str, hours: &'a str) -> Vec<&'a str> {
    vec![
        "collect",
        "--hours",
        hours,
        "--episode-seconds",
        "25..50",
        "--vehicles",
        "30..40",
        "--pedestrians",
        "50..60",
        "--seed",
        "3",
        "--workers",
        "2",
        "--out",
        out,
    ]
}

fn frames_and_bytes(dir: &Path) -> (usize, Vec<(u64, Vec<u8>)>) {
    let eps = dataset::episodes(dir).unwrap();
    let mut frames = 0;
    let mut bytes = Vec::new();
    for (k, p) in eps {
        frames += EpisodeReader::open(&p).unwrap().len();
        bytes.push((k, std::fs::read(&p).unwrap()));
    }
    (frames, bytes)
}

#[test]
fn collect_verify_stats_export() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("train");
    let out_s = out.to_str().unwrap();
    let (ok, stdout, err) = sim(&collect_args(out_s, "0.1"));
    assert!(ok, "{err}");
    assert!(stdout.contains("frames/s"), "{stdout}");

    // Every file and frame checks out, and there are 0.1 h of frames.
    let (ok, stdout, err) = sim(&["dataset", "verify", out_s]);
    assert!(ok, "{err}");
    assert!(stdout.contains("all checksums and images good"), "{stdout}");
    let s = stats::gather(&out).unwrap();
    assert!(s.frames >= 3600, "{} frames", s.frames);
    // All four driving commands, and intentions that are not all 1.
    for code in [2u8, 3, 4, 5] {
        assert!(
            s.commands.get(&code).copied().unwrap_or(0) > 0,
            "no command {code}: {:?}",
            s.commands
        );
    }
    for (k, name) in ["traffic light", "vehicle"].iter().enumerate() {
        let below = s.frames - s.intentions[k][stats::BINS];
        assert!(below > 0, "{name} intention is always 1");
    }
    assert!(s.weathers.keys().all(|w| sim::weather::TRAIN.contains(w)));

    // Compact: ≤ 25 KB per frame.
    let bytes: u64 = dataset::episodes(&out)
        .unwrap()
        .iter()
        .map(|(_, p)| std::fs::metadata(p).unwrap().len())
        .sum();
    assert!(
        bytes / (s.frames as u64) < 25_000,
        "{} bytes per frame",
        bytes / s.frames as u64
    );

    let (ok, stdout, err) = sim(&["dataset", "stats", out_s]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("LEFT") && stdout.contains("RIGHT") && stdout.contains("STRAIGHT"),
        "{stdout}"
    );
    assert!(out.join("stats.png").exists());

    // coiltraine's layout, with the original key names.
    let first = dataset::episodes(&out).unwrap()[0].clone();
    let one = tmp.path().join("one");
    std::fs::create_dir_all(&one).unwrap();
    std::fs::copy(&first.1, one.join(first.1.file_name().unwrap())).unwrap();
    let coil = tmp.path().join("coil");
    let (ok, _, err) = sim(&[
        "dataset",
        "export",
        "--format",
        "coil",
        one.to_str().unwrap(),
        coil.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let ep = coil.join(format!("episode_{:05}", first.0));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ep.join("measurements_00010.json")).unwrap())
            .unwrap();
    for key in [
        "steer",
        "throttle",
        "brake",
        "directions",
        "stop_traffic_lights",
        "stop_vehicle",
        "stop_pedestrian",
        "steer_noise",
    ] {
        assert!(m.get(key).is_some(), "no {key} in {m}");
    }
    assert!(m["playerMeasurements"].get("forwardSpeed").is_some());
    let seg = image::open(ep.join("SemanticSeg_00010.png")).unwrap();
    assert_eq!(seg.color(), image::ColorType::L8);
    assert_eq!((seg.width(), seg.height()), (200, 88));
    let rgb = image::open(ep.join("CentralRGB_00010.png")).unwrap();
    assert_eq!(rgb.color(), image::ColorType::Rgb8);
    assert!(ep.join("metadata.json").exists());
}

#[test]
fn a_truncated_episode_fails_verify_with_its_name_and_place() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let (ok, _, err) = sim(&collect_args(out.to_str().unwrap(), "0.005"));
    assert!(ok, "{err}");
    let (_, path) = dataset::episodes(&out).unwrap().remove(0);
    let len = std::fs::metadata(&path).unwrap().len();
    let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    f.set_len(len / 2).unwrap();
    let (ok, _, err) = sim(&["dataset", "verify", out.to_str().unwrap()]);
    assert!(!ok, "verify passed a truncated file");
    let name = path.file_name().unwrap().to_str().unwrap();
    assert!(err.contains(name) && err.contains("truncated"), "{err}");
    assert!(
        err.contains("declares") || err.contains("stray bytes"),
        "{err}"
    );
}

/// `sim ARGS` started in the background, quiet, for a test to kill or
/// overlap.
fn spawn_sim(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(args)
        .env("LP_NUM_THREADS", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

/// A temporary directory with a whole reference collection of `hours` in
/// `whole`, and the path `other` for the run a test interrupts.
fn with_reference(hours: &str, other: &str) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let (ok, _, err) = sim(&collect_args(whole.to_str().unwrap(), hours));
    assert!(ok, "{err}");
    let other = tmp.path().join(other);
    (tmp, whole, other)
}

#[test]
fn a_killed_collection_resumes_to_the_same_dataset() {
    let (_tmp, whole, killed) = with_reference("0.03", "killed");

    // Kill the second collection once it has written its first episode.
    let mut child = spawn_sim(&collect_args(killed.to_str().unwrap(), "0.03"));
    let started = std::time::Instant::now();
    loop {
        let written = killed.exists() && !dataset::episodes(&killed).unwrap().is_empty();
        if written || started.elapsed().as_secs() > 300 {
            break;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("collection finished ({status}) before it could be killed");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !killed.join("summary.ron").exists(),
        "it was killed before finishing"
    );

    // Run again with the same command: it resumes and ends where the whole run did.
    let (ok, _, err) = sim(&collect_args(killed.to_str().unwrap(), "0.03"));
    assert!(ok, "{err}");
    let (fa, ba) = frames_and_bytes(&whole);
    let (fb, bb) = frames_and_bytes(&killed);
    assert!(fa >= 1080);
    assert_eq!(fa, fb, "frame counts differ");
    assert!(ba == bb, "episode files differ");
    assert_eq!(
        std::fs::read_to_string(whole.join("summary.ron")).unwrap(),
        std::fs::read_to_string(killed.join("summary.ron")).unwrap()
    );
    // And a third run has nothing left to do.
    let (ok, stdout, err) = sim(&collect_args(killed.to_str().unwrap(), "0.03"));
    assert!(ok, "{err}");
    assert!(!stdout.contains("this run:"), "{stdout}");
}

#[test]
fn other_settings_in_the_same_directory_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    std::fs::create_dir_all(&out).unwrap();
    let cfg = sim::collect::CollectConfig::paper(sim::collect::Split::Train);
    std::fs::write(out.join("collection.ron"), ron::to_string(&cfg).unwrap()).unwrap();
    let (ok, _, err) = sim(&collect_args(out.to_str().unwrap(), "0.01"));
    assert!(!ok);
    assert!(err.contains("other settings"), "{err}");
}

#[test]
fn a_light_setback_out_of_range_is_refused_naming_the_setting() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let mut args = collect_args(out.to_str().unwrap(), "0.01");
    args.push("--light-setback=-1");
    let (ok, _, err) = sim(&args);
    assert!(!ok);
    assert!(err.contains("light_setback_m"), "{err}");
    // And a file without the setting reads as setback 0, as before it existed.
    let src = ron::to_string(&sim::collect::CollectConfig::paper(
        sim::collect::Split::Train,
    ))
    .unwrap();
    assert!(!src.contains("light_setback_m"), "{src}");
    let cfg = sim::collect::CollectConfig::from_ron(&src, std::path::Path::new("c.ron")).unwrap();
    assert_eq!(cfg.light_setback_m, 0.0);
}

/// `sim ARGS` through `sh` with a file-size limit of `kb` KiB and SIGXFSZ
/// ignored, so a write past it fails as on a full disk (EFBIG) instead of
/// killing the process.
fn sim_with_file_limit(kb: u64, args: &[&str]) -> (bool, String) {
    let mut all = vec![
        "-c",
        "trap '' XFSZ; ulimit -f \"$1\"; shift; exec \"$@\"",
        "sh",
    ];
    let kb = kb.to_string();
    all.push(&kb);
    all.push(env!("CARGO_BIN_EXE_sim"));
    all.extend_from_slice(args);
    let (ok, _, err) = run("sh", &all);
    (ok, err)
}

#[test]
fn a_collection_that_cannot_write_stops_naming_the_file_and_resumes_to_the_same_dataset() {
    let (_tmp, whole, full) = with_reference("0.01", "full");
    // 256 KiB: the settings file fits, the first episode does not.
    let (ok, err) = sim_with_file_limit(256, &collect_args(full.to_str().unwrap(), "0.01"));
    assert!(!ok, "it must fail");
    assert!(
        err.contains(full.to_str().unwrap()) && err.contains("File too large"),
        "{err}"
    );
    let left: Vec<String> = std::fs::read_dir(&full)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".sam"))
        .collect();
    assert!(left.is_empty(), "no episode may pass for whole: {left:?}");
    // Space again: the same command finishes the collection, identical.
    let (ok, _, err) = sim(&collect_args(full.to_str().unwrap(), "0.01"));
    assert!(ok, "{err}");
    assert!(
        frames_and_bytes(&whole) == frames_and_bytes(&full),
        "datasets differ"
    );
}

#[test]
fn a_second_collection_into_the_same_directory_is_refused_while_the_first_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let args = collect_args(out.to_str().unwrap(), "0.2");
    let mut first = spawn_sim(&args);
    // The first holds the lock once it has written its settings.
    let started = std::time::Instant::now();
    while !out.join("collection.ron").exists() && started.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let (ok, _, err) = sim(&args);
    let still_running = first.try_wait().unwrap().is_none();
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(
        still_running,
        "the first collection ended before the test could overlap it"
    );
    assert!(!ok, "the second collection must be refused");
    assert!(
        err.contains("is in use by another run") && err.contains("sim collect, process"),
        "{err}"
    );
}

#[test]
fn three_shards_into_one_directory_write_the_unsharded_runs_episodes() {
    let (_tmp, whole, sharded) = with_reference("0.05", "sharded");
    let out = sharded.to_str().unwrap();
    // The three shards at once, into the same directory.
    let children: Vec<_> = (0..3)
        .map(|i| {
            let part = format!("{i}/3");
            let mut args = collect_args(out, "0.03");
            args.retain(|a| *a != "--workers" && *a != "2");
            args.extend(["--workers", "1", "--shard", &part]);
            spawn_sim(&args)
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let (frames, files) = frames_and_bytes(&sharded);
    assert!(frames >= 1080, "{frames} frames for 0.03 h");
    let (_, reference) = frames_and_bytes(&whole);
    let mut compared = 0;
    for (k, bytes) in &files {
        if let Some((_, want)) = reference.iter().find(|(r, _)| r == k) {
            assert!(
                bytes == want,
                "episode {k} differs from the unsharded run's"
            );
            compared += 1;
        }
    }
    assert!(compared >= 3, "only {compared} episodes to compare");
    for i in 0..3 {
        let summary = sharded.join(format!("summary.shard-{i}-of-3.ron"));
        let text = std::fs::read_to_string(&summary).unwrap();
        assert!(text.contains("frames"), "{text}");
    }
    assert!(!sharded.join("summary.ron").exists());
    // Running a shard again finds its part done.
    let mut args = collect_args(out, "0.03");
    args.extend(["--shard", "1/3"]);
    let (ok, stdout, err) = sim(&args);
    assert!(ok, "{err}");
    assert!(!stdout.contains("this run:"), "{stdout}");
}
