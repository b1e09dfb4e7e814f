//! Route planning and navigation commands on the ladder town.

mod common;

use sim::route::{Command, RouteError, TURN_LOOKAHEAD_M, plan, plan_spawns};
use sim::town::LaneKind;

#[test]
fn routes_are_connected_and_end_at_the_goal() {
    let t = common::ladder(24);
    for a in 0..24 {
        for b in 0..24 {
            if a == b {
                continue;
            }
            let r = plan_spawns(&t, a, b).unwrap();
            for w in r.lanes.windows(2) {
                assert!(t.lane(w[0]).successors.contains(&w[1]));
            }
            let (sa, sb) = (&t.spawn_points()[a], &t.spawn_points()[b]);
            assert!(
                r.line.point_at(0.0).distance(sa.pos) < 1e-3,
                "spawn positions are stored to 0.1 mm"
            );
            assert!(r.line.point_at(r.length()).distance(sb.pos) < 1e-3);
            assert!(r.length() >= sa.pos.distance(sb.pos) - 1e-3);
            let lane_sum: f64 = r.lanes.iter().map(|&l| t.lane(l).length()).sum();
            assert!(r.length() <= lane_sum + 1e-6);
        }
    }
}

#[test]
fn same_lane_ahead_is_direct_and_behind_goes_around() {
    let t = common::ladder(24);
    let (a, b) = (&t.spawn_points()[0], &t.spawn_points()[1]);
    assert_eq!(a.lane, b.lane, "spawn points 0 and 1 share lane 0");
    let ahead = plan(&t, (a.lane, a.s), (b.lane, b.s)).unwrap();
    assert_eq!(ahead.lanes, vec![a.lane]);
    assert!((ahead.length() - (b.s - a.s)).abs() < 1e-9);
    assert_eq!(ahead.turns(), vec![]);
    let behind = plan(&t, (b.lane, b.s), (a.lane, a.s)).unwrap();
    assert!(behind.lanes.len() > 2 && behind.lanes.first() == behind.lanes.last());
    assert!(behind.length() > 100.0);
}

#[test]
fn commands_follow_carla_rules() {
    let t = common::ladder(24);
    let r = plan(
        &t,
        (t.spawn_points()[2].lane, 0.0),
        (t.spawn_points()[20].lane, 5.0),
    )
    .unwrap();
    assert!(!r.crossings.is_empty());
    let (start, end, turn) = r.crossings[0];
    assert!(start > TURN_LOOKAHEAD_M + 1.0, "test needs a long approach");
    assert_eq!(r.command_at(0.0), Command::LaneFollow);
    assert_eq!(
        r.command_at(start - TURN_LOOKAHEAD_M - 0.1),
        Command::LaneFollow
    );
    assert_eq!(r.command_at(start - TURN_LOOKAHEAD_M + 0.1), turn);
    assert_eq!(r.command_at((start + end) / 2.0), turn);
    assert_eq!(r.command_at(r.length() - 1.0), Command::ReachGoal);
    // The command of each crossing matches the connector's movement.
    for (&l, &(_, _, cmd)) in r
        .lanes
        .iter()
        .filter(|&&l| matches!(t.lane(l).kind, LaneKind::Connector { .. }))
        .zip(&r.crossings)
    {
        let LaneKind::Connector { movement, .. } = t.lane(l).kind else {
            unreachable!()
        };
        assert_eq!(format!("{movement:?}").to_uppercase(), cmd.name());
    }
    // Spans tile the route.
    let spans = r.command_spans();
    assert_eq!(spans.first().unwrap().0, 0.0);
    assert!((spans.last().unwrap().1 - r.length()).abs() < 1e-9);
    assert_eq!(spans.last().unwrap().2, Command::ReachGoal);
    for w in spans.windows(2) {
        assert_eq!(w[0].1, w[1].0);
        assert_ne!(w[0].2, w[1].2);
    }
    assert_eq!(
        [0, 2, 3, 4, 5].map(|c| Command::from_code(c).unwrap().code()),
        [0, 2, 3, 4, 5]
    );
    assert_eq!(Command::from_code(1), None);
}

#[test]
fn missing_spawn_point_is_an_error() {
    let t = common::ladder(5);
    let e = plan_spawns(&t, 0, 5).unwrap_err();
    assert_eq!(
        e,
        RouteError::NoSpawnPoint {
            town: "Ladder".into(),
            count: 5,
            index: 5
        }
    );
    assert_eq!(
        e.to_string(),
        "Ladder has 5 spawn points, there is no spawn point 5"
    );
}
