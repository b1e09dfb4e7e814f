//! The `sim` commands, run as a user runs them.

use std::process::Command;

fn sim(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn info_prints_the_table() {
    let (ok, out, err) = sim(&["info", "--town", "Town02", "--step", "0.5"]);
    assert!(ok, "{err}");
    assert!(out.contains("| T-junctions | 8 |"), "{out}");
    assert!(out.contains("| traffic lights | 24 |"), "{out}");
    assert!(out.contains("sidewalk area"), "{out}");
}

#[test]
fn map_writes_a_picture_with_a_route() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.png");
    let (ok, stdout, err) = sim(&[
        "map",
        "--town",
        "Town02",
        "--route",
        "19:66",
        "--scale",
        "1.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("wrote"));
    let img = image::open(&out).unwrap().to_rgb8();
    let (lo, hi) = sim::Town::load(sim::assets::town_path("Town02"))
        .unwrap()
        .bounds();
    assert!(
        img.width() >= ((hi.x - lo.x) * 1.5) as u32
            && img.width() < ((hi.x - lo.x) * 1.5) as u32 + 100
    );
    // The route's LANE_FOLLOW colour is in the picture.
    assert!(img.pixels().any(|p| p.0 == [40, 110, 255]));
}

#[test]
fn routes_lists_every_pair() {
    let (ok, out, err) = sim(&["routes", "--suite", "corl2017", "--town", "Town01"]);
    assert!(ok, "{err}");
    assert!(out.contains("75 routes, all planned."), "{out}");
}

#[test]
fn bad_input_gets_a_clear_error() {
    let (ok, _, err) = sim(&[
        "map",
        "--town",
        "Town01",
        "--route",
        "5:999",
        "--out",
        "/tmp/never.png",
    ]);
    assert!(!ok);
    assert!(err.contains("there is no spawn point 999"), "{err}");
    let (ok, _, err) = sim(&["info", "--town", "NoSuchTown"]);
    assert!(!ok);
    assert!(err.contains("NoSuchTown.ron: cannot read"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.txt");
    std::fs::write(&bad, "1,2,3\n").unwrap();
    let style = concat!(env!("CARGO_MANIFEST_DIR"), "/../towns/style/Town01.ron");
    let (ok, _, err) = sim(&[
        "town",
        "import-carla",
        bad.to_str().unwrap(),
        "--style",
        style,
        "--out",
        dir.path().join("t.ron").to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("bad.txt:1:"), "{err}");
}

#[test]
fn run_reports_traffic_and_writes_a_gif() {
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("t.gif");
    let (ok, out, err) = sim(&[
        "run",
        "--town",
        "Town02",
        "--vehicles",
        "10",
        "--pedestrians",
        "20",
        "--seconds",
        "4",
        "--gif",
        gif.to_str().unwrap(),
        "--gif-every",
        "1",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("NPC–NPC collisions"), "{out}");
    assert!(out.contains("wrote"), "{out}");
    assert!(gif.exists() && dir.path().join("t.png").exists());
    let frames = image::AnimationDecoder::into_frames(
        image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
            std::fs::File::open(&gif).unwrap(),
        ))
        .unwrap(),
    );
    assert_eq!(frames.count(), 4);
}

#[test]
fn bench_step_prints_a_rate_and_bad_counts_fail() {
    let (ok, out, err) = sim(&[
        "bench-step",
        "--town",
        "Town02",
        "--vehicles",
        "5",
        "--pedestrians",
        "5",
        "--frames",
        "20",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("frames/s"), "{out}");
    let (ok, _, err) = sim(&[
        "run",
        "--town",
        "Town02",
        "--vehicles",
        "500",
        "--seconds",
        "1",
    ]);
    assert!(!ok);
    assert!(err.contains("vehicles do not fit"), "{err}");
}

#[test]
fn expert_shards_merge_into_the_unsharded_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let base = [
        "expert",
        "--town",
        "Town02",
        "--vehicles",
        "5",
        "--pedestrians",
        "5",
        "--routes",
        "5",
        "--seed",
        "3",
    ];
    let (ok, whole, err) = sim(&[&base[..], &["--out", out]].concat());
    assert!(ok, "{err}");
    assert!(whole.contains("/5 routes clean to the goal"), "{whole}");
    let mut files = Vec::new();
    for i in 0..3 {
        let shard = format!("{i}/3");
        let (ok, part, err) = sim(&[&base[..], &["--shard", &shard, "--out", out]].concat());
        assert!(ok, "{err}");
        let n = if i < 2 { 2 } else { 1 };
        assert!(part.contains(&format!("/{n} routes clean")), "{part}");
        files.push(dir.path().join(format!("expert.shard-{i}-of-3.ron")));
    }
    let names: Vec<&str> = files.iter().map(|p| p.to_str().unwrap()).collect();
    let (ok, merged, err) = sim(&[&["expert", "--merge"][..], &names].concat());
    assert!(ok, "{err}");
    assert_eq!(merged, whole);
    let unsharded = std::fs::read_to_string(dir.path().join("expert.ron")).unwrap();
    let records = sim::expert::runs::ExpertRun::read(&dir.path().join("expert.ron")).unwrap();
    assert_eq!(records.outcomes.len(), 5, "{unsharded}");
    // Two shards of three: the report says what is missing.
    let (ok, part, err) = sim(&["expert", "--merge", names[0], names[2]]);
    assert!(ok, "{err}");
    assert!(
        part.starts_with("shards 0/3, 2/3: 3 of the run's 5 routes"),
        "{part}"
    );
    // A shard twice is refused, naming it.
    let (ok, _, err) = sim(&["expert", "--merge", names[1], names[1]]);
    assert!(!ok);
    assert!(err.contains("shard 1 of 3 is given twice"), "{err}");
}
