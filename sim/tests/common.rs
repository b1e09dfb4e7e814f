//! Small towns written for the tests.

#![allow(dead_code)]

use std::path::Path;
use std::sync::Arc;

use sim::carla::{ImportOptions, PlannerGraph, import};
use sim::town::{Style, Town};

/// An undirected planner edge between two grid nodes.
pub type GraphEdge = ((i32, i32), (i32, i32));

/// A planner header (Town01's offsets) followed by `edges`, both directions.
pub fn planner_text(edges: &[GraphEdge]) -> String {
    let mut s = String::from(
        "0.0,0.0,-38.11\n0.0,0.0,0.0\n1.0,1.0,1.0\n-16.43022,-16.43022,0.000\n25, 25\n",
    );
    for (a, b) in edges {
        let len = (a.0 - b.0).abs() + (a.1 - b.1).abs();
        s += &format!("{},{} {},{} {len}\n", a.0, a.1, b.0, b.1);
        s += &format!("{},{} {},{} {len}\n", b.0, b.1, a.0, a.1);
    }
    s
}

/// A 20 × 10 node rectangle with a rung in the middle: two T-junctions,
/// four corners, three roads.
pub const LADDER: &[GraphEdge] = &[
    ((0, 0), (10, 0)),
    ((10, 0), (20, 0)),
    ((20, 0), (20, 10)),
    ((20, 10), (10, 10)),
    ((10, 10), (0, 10)),
    ((0, 10), (0, 0)),
    ((10, 0), (10, 10)),
];

/// The style committed for Town01.
pub fn style() -> Style {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../towns/style/Town01.ron");
    ron::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The ladder town, imported with `spawn_points` spawn points.
pub fn ladder(spawn_points: usize) -> Town {
    let g = PlannerGraph::parse(&planner_text(LADDER), Path::new("ladder.txt")).unwrap();
    let mut opts = ImportOptions::new("Ladder", style());
    opts.spawn_points = spawn_points;
    import(&g, &opts).unwrap().0
}

/// Metres per planner node.
pub const NODE_M: f64 = 50.0 * 0.1643;

/// A straight road lane at least 150 m long.
pub fn straight_lane(t: &Town) -> usize {
    t.lanes()
        .iter()
        .find(|l| {
            matches!(l.kind, sim::town::LaneKind::Road { .. })
                && l.points.len() == 2
                && l.length() > 150.0
        })
        .unwrap()
        .id
}

/// Puts the ego `s` metres along `lane`, facing along it at `speed`.
pub fn start_on(w: &mut sim::world::World, lane: usize, s: f64, speed: f64) {
    let line = w.town().lane(lane).line.clone();
    w.teleport_ego(
        line.point_at(s),
        sim::geom::yaw_of(line.direction_at(s)),
        speed,
    );
}

/// The committed Town01.
pub fn town01() -> Arc<Town> {
    Arc::new(Town::load(sim::assets::town_path("Town01")).unwrap())
}

/// `t` with no traffic and the ego at spawn point 10.
pub fn empty_world(t: &Arc<Town>) -> sim::world::World {
    sim::world::World::new(sim::world::Scenario {
        town: t.clone(),
        weather: 1,
        vehicles: 0,
        pedestrians: 0,
        seed: 1,
        ego: Some(10),
    })
    .unwrap()
}
