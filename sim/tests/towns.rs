//! The committed towns against CARLA 0.8.4's figures
//! (`BENCHMARK_PROTOCOL.md` §5).

use std::path::Path;

use glam::DVec2;
use sim::Town;
use sim::carla::{ImportOptions, PlannerGraph, RouteShape, import, read_lights};
use sim::route::{Command, plan_spawns};
use sim::suite::PoseLists;

fn town(name: &str) -> Town {
    Town::load(sim::assets::town_path(name)).unwrap()
}

fn within(got: f64, want: f64, share: f64) -> bool {
    (got / want - 1.0).abs() <= share
}

/// Junction positions from the protocol, CARLA frame (y mirrored in ours).
const TOWN01_JUNCTIONS: [(f64, f64); 12] = [
    (90.4, 0.0),
    (90.4, 57.5),
    (90.4, 131.4),
    (90.4, 197.2),
    (90.4, 328.6),
    (156.1, 0.0),
    (156.1, 57.5),
    (336.8, 0.0),
    (336.8, 57.5),
    (336.8, 131.4),
    (336.8, 197.2),
    (336.8, 328.6),
];
const TOWN02_JUNCTIONS: [(f64, f64); 8] = [
    (-5.4, 189.6),
    (43.8, 189.6),
    (43.8, 238.9),
    (43.8, 304.6),
    (134.2, 189.6),
    (134.2, 238.9),
    (191.7, 189.6),
    (191.7, 238.9),
];

fn check(name: &str, junctions: &[(f64, f64)], centre_km: f64, lights: usize, spawns: usize) {
    let t = town(name);
    let s = t.stats(0.25);
    assert_eq!(s.t_junctions, junctions.len(), "{name}");
    assert_eq!(s.other_junctions, 0);
    assert_eq!(s.corners, 4, "{name}");
    assert_eq!(s.lights, lights, "{name}");
    assert!(s.spawn_points >= spawns, "{name}");
    assert!(
        within(s.centre_line_m, centre_km * 1000.0, 0.05),
        "{name}: {} m",
        s.centre_line_m
    );
    // Road area ≈ CARLA's (Town01 ≈ 23,200 m², Town02 ≈ 10,400 m²).
    let area = if name == "Town01" { 23_200.0 } else { 10_400.0 };
    assert!(
        within(s.road_area_m2, area, 0.05),
        "{name}: {} m²",
        s.road_area_m2
    );
    for (x, y) in junctions {
        let want = DVec2::new(*x, -*y);
        assert!(
            t.junctions().iter().any(|j| j.centre.distance(want) < 0.1),
            "{name}: no junction at {want}"
        );
    }
    for j in t.junctions() {
        assert_eq!(
            t.lights_of(j.id).count(),
            3,
            "{name}: one light per approach"
        );
    }
}

#[test]
fn town01_matches_carla() {
    check("Town01", &TOWN01_JUNCTIONS, 2.900, 36, 152);
}

#[test]
fn town02_matches_carla() {
    check("Town02", &TOWN02_JUNCTIONS, 1.298, 24, 83);
}

#[test]
fn towns_look_different() {
    let (a, b) = (town("Town01"), town("Town02"));
    assert_ne!(a.scenery().style, b.scenery().style);
    assert!(a.scenery().buildings.len() > 100 && b.scenery().buildings.len() > 40);
    let mean_height = |t: &Town| {
        t.scenery().buildings.iter().map(|b| b.height).sum::<f64>()
            / t.scenery().buildings.len() as f64
    };
    assert!(
        mean_height(&b) > mean_height(&a) + 3.0,
        "Town02 is the taller town"
    );
}

/// The committed files are exactly what the importer makes from CARLA's
/// files (run where `../shared/reference` is present, as in CI).
#[test]
fn committed_towns_are_the_importers_output() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let reference = root.join("../shared/reference/carla084");
    if !reference.is_dir() {
        eprintln!("skipped: {} not present", reference.display());
        return;
    }
    for (name, spawns) in [("Town01", 152), ("Town02", 83)] {
        let n = &name[4..];
        let graph = PlannerGraph::read(&reference.join(format!("{name}.txt"))).unwrap();
        let style = ron::from_str(
            &std::fs::read_to_string(root.join(format!("towns/style/{name}.ron"))).unwrap(),
        )
        .unwrap();
        let mut opts = ImportOptions::new(name, style);
        opts.spawn_points = spawns;
        opts.lights = Some(read_lights(&reference.join(format!("lights_town{n}.txt"))).unwrap());
        opts.shapes = shapes(name);
        let (t, report) = import(&graph, &opts).unwrap();
        assert_eq!(
            report.lights_defaulted, 0,
            "{name}: every light sits at CARLA's position"
        );
        assert!(report.lights_unused.is_empty());
        let committed = std::fs::read_to_string(root.join(format!("towns/{name}.ron"))).unwrap();
        assert!(
            t.to_ron() == committed,
            "towns/{name}.ron differs from the importer's output: regenerate it (README)"
        );
    }
}

/// CoRL2017's straight (no turn) and one-curve (one turn) pairs of a town.
fn shapes(name: &str) -> Vec<RouteShape> {
    let lists = PoseLists::load(&sim::assets::suite_path("corl2017")).unwrap();
    let tasks = &lists.poses[name];
    let mut out = Vec::new();
    for (task, turns) in [("straight", 0), ("one_curve", 1)] {
        out.extend(
            tasks[task]
                .iter()
                .map(|&(start, goal)| RouteShape { start, goal, turns }),
        );
    }
    out
}

/// The spawn numbering keeps CoRL2017's promises for (almost) all pairs:
/// 49 of 50 in Town01 and 47 of 50 in Town02 as committed.
#[test]
fn corl2017_straight_and_one_curve_pairs_have_their_shape() {
    for (name, at_least) in [("Town01", 49), ("Town02", 47)] {
        let t = town(name);
        let met = shapes(name)
            .iter()
            .filter(|s| {
                let r = plan_spawns(&t, s.start, s.goal).unwrap();
                let turns = r
                    .turns()
                    .iter()
                    .filter(|c| matches!(c, Command::Left | Command::Right))
                    .count();
                turns == s.turns && r.length() >= sim::carla::MIN_SHAPED_ROUTE_M
            })
            .count();
        assert!(met >= at_least, "{name}: {met} of 50 route shapes");
    }
}

#[test]
fn a_video_caption_leaves_the_route_label_and_legend_alone() {
    use sim::map::{Canvas, MapOptions};
    let town = sim::Town::load(sim::assets::town_path("Town01")).unwrap();
    let route = sim::route::plan_spawns(&town, 105, 29).unwrap();
    let opts = MapOptions {
        scale: 1.0,
        spawn_points: false,
        spawn_labels: false,
        legend_lines: 0,
        route: Some((route, "105 -> 29".into())),
    };
    let plain = Canvas::new(&town, &opts).to_image();
    let mut captioned = Canvas::new(&town, &opts);
    captioned.caption("t = 464.5 s  LEFT  0 km/h");
    let captioned = captioned.to_image();
    let rows_differing: Vec<u32> = (0..plain.height())
        .filter(|&y| (0..plain.width()).any(|x| plain.get_pixel(x, y) != captioned.get_pixel(x, y)))
        .collect();
    assert!(!rows_differing.is_empty(), "the caption was drawn");
    // The town's name, the route's label and the five legend lines end at
    // 134 px; the caption starts below them.
    assert!(
        rows_differing[0] >= 134,
        "the caption covers the header from row {}",
        rows_differing[0]
    );
}
