//! The CARLA importer on small graphs written for the test.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use common::*;
use glam::DVec2;
use sim::carla::{ImportError, ImportOptions, PlannerGraph, import, parse_lights};
use sim::town::{LaneKind, Movement};

#[test]
fn ladder_has_the_expected_network() {
    let t = ladder(20);
    let s = t.stats(0.25);
    assert_eq!(s.t_junctions, 2);
    assert_eq!(s.corners, 4);
    assert_eq!(s.roads, 3);
    assert_eq!(s.lights, 6, "one light per approach");
    assert_eq!(s.spawn_points, 20);
    // Each T-junction: 3 approaches × 2 exits.
    assert_eq!(s.connectors, 12);
    let lefts = t
        .lanes()
        .iter()
        .filter(|l| {
            matches!(
                l.kind,
                LaneKind::Connector {
                    movement: Movement::Left,
                    ..
                }
            )
        })
        .count();
    let rights = t
        .lanes()
        .iter()
        .filter(|l| {
            matches!(
                l.kind,
                LaneKind::Connector {
                    movement: Movement::Right,
                    ..
                }
            )
        })
        .count();
    assert_eq!((lefts, rights), (4, 4));
    // 70 nodes of centre line, less what the four 12 m arcs cut from their corners.
    let want = 70.0 * NODE_M - 4.0 * (2.0 * 12.0 - PI * 12.0 / 2.0);
    assert!(
        (s.centre_line_m - want).abs() < 0.05,
        "{} vs {want}",
        s.centre_line_m
    );
    // Road area ≈ centre line × 8 m.
    assert!(
        (s.road_area_m2 / (s.centre_line_m * 8.0) - 1.0).abs() < 0.03,
        "{}",
        s.road_area_m2
    );
}

#[test]
fn node_coordinates_follow_carla_and_mirror_y() {
    let g = PlannerGraph::parse(&planner_text(LADDER), Path::new("x.txt")).unwrap();
    let p = g.carla_position((10, 10));
    assert!((p.x - (12.0 * 50.0 * 0.1643 - 16.43022)).abs() < 1e-9);
    assert_eq!(g.position((10, 10)), DVec2::new(p.x, -p.y));
}

#[test]
fn right_hand_traffic_and_turn_geometry() {
    let t = ladder(10);
    for l in t.lanes() {
        if let LaneKind::Road { road, forward } = l.kind {
            let r = &t.roads()[road];
            let line = sim::geom::Polyline::new(r.centre.clone());
            let mid = l.line.point_at(l.length() / 2.0);
            let pr = line.project(mid);
            // Forward lanes are right of the centre line (negative lateral).
            assert!(
                (pr.lateral - if forward { -2.0 } else { 2.0 }).abs() < 1e-6,
                "lane {} lateral {}",
                l.id,
                pr.lateral
            );
        }
        if let LaneKind::Connector { junction, movement } = l.kind {
            let c = t.junctions()[junction].centre;
            let (a, b) = (l.points[0], *l.points.last().unwrap());
            let din = l.line.direction_at(0.0);
            let dout = l.line.direction_at(l.length());
            let cross = din.perp_dot(dout);
            match movement {
                Movement::Left => assert!(cross > 0.99),
                Movement::Right => assert!(cross < -0.99),
                Movement::Straight => assert!(din.dot(dout) > 0.999),
            }
            // Ends on the junction square's boundary.
            for p in [a, b] {
                assert!(((p - c).abs().max_element() - 8.0).abs() < 1e-6);
            }
            // Right turns hug the curb (radius 6), left turns are wider (radius 10).
            let expect = match movement {
                Movement::Right => 6.0 * PI / 2.0,
                Movement::Left => 10.0 * PI / 2.0,
                Movement::Straight => 16.0,
            };
            assert!(
                (l.length() - expect).abs() < 0.02,
                "{movement:?} {}",
                l.length()
            );
        }
    }
}

#[test]
fn lights_take_carla_positions_when_near() {
    let g = PlannerGraph::parse(&planner_text(LADDER), Path::new("x.txt")).unwrap();
    let plain = import(&g, &ImportOptions::new("L", style())).unwrap().0;
    let moved = plain.lights()[0].pos + DVec2::new(0.7, -0.4);
    let text = format!("{} {}\n", moved.x, -moved.y);
    let carla = parse_lights(&text, Path::new("l.txt")).unwrap();
    let mut opts = ImportOptions::new("L", style());
    opts.lights = Some(carla);
    let (t, report) = import(&g, &opts).unwrap();
    assert_eq!(report.lights_matched, 1);
    assert_eq!(report.lights_defaulted, 5);
    assert!(t.lights()[0].pos.distance(moved) < 1e-9);
}

#[test]
fn import_is_deterministic() {
    let a = ladder(30).to_ron();
    let b = ladder(30).to_ron();
    assert_eq!(a, b);
}

fn parse_err(text: &str) -> String {
    match PlannerGraph::parse(text, Path::new("bad.txt")) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted a bad planner file"),
    }
}

#[test]
fn malformed_planner_files_name_the_line() {
    let good = planner_text(LADDER);
    assert!(parse_err("0,0,0\n").starts_with("bad.txt:1:"));
    let diag = good.replacen("0,0 10,0 10", "0,0 10,3 13", 1);
    assert!(
        parse_err(&diag).contains("bad.txt:6: edge is not along a grid axis"),
        "{}",
        parse_err(&diag)
    );
    let len = good.replacen("0,0 10,0 10", "0,0 10,0 9", 1);
    assert!(parse_err(&len).contains("bad.txt:6: edge length 9 but its nodes are 10 apart"));
    let junk = good.replacen("0,0 10,0 10", "0,0 ten", 1);
    assert!(parse_err(&junk).contains("bad.txt:6: expected an edge"));
    let one_way: String = good
        .lines()
        .enumerate()
        .filter(|(i, _)| *i != 6)
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    assert!(
        parse_err(&one_way).contains("bad.txt:6: one-way edge"),
        "{}",
        parse_err(&one_way)
    );
}

#[test]
fn unusable_graphs_are_rejected() {
    let opts = ImportOptions::new("x", style());
    let run = |edges: &[GraphEdge]| {
        let g = PlannerGraph::parse(&planner_text(edges), Path::new("g.txt")).unwrap();
        match import(&g, &opts) {
            Err(ImportError::Graph { message, .. }) => message,
            other => panic!("expected a graph error, got {other:?}"),
        }
    };
    let mut dead_end = LADDER.to_vec();
    dead_end.push(((10, 10), (10, 15)));
    assert!(run(&dead_end).contains("dead end"));
    let ring = [
        ((0, 0), (10, 0)),
        ((10, 0), (10, 10)),
        ((10, 10), (0, 10)),
        ((0, 10), (0, 0)),
    ];
    assert!(run(&ring).contains("no junction"));
    let short = [
        ((0, 0), (1, 0)),
        ((1, 0), (20, 0)),
        ((20, 0), (20, 10)),
        ((20, 10), (1, 10)),
        ((1, 10), (0, 10)),
        ((0, 10), (0, 0)),
        ((1, 0), (1, 10)),
    ];
    assert!(run(&short).contains("too short"));
}
