//! Lane, surface and footprint queries on the ladder town.

mod common;

use glam::DVec2;
use proptest::prelude::*;
use sim::geom::{OrientedBox, yaw_of};
use sim::town::{LaneKind, Surface, Town};

/// The rung road (junction to junction, straight, north–south) and a point
/// in its middle.
fn rung(t: &Town) -> (usize, DVec2, DVec2) {
    let r = t
        .roads()
        .iter()
        .find(|r| r.centre.len() == 2)
        .expect("the ladder's rung is straight");
    let dir = (r.centre[1] - r.centre[0]).normalize();
    (r.id, (r.centre[0] + r.centre[1]) / 2.0, dir)
}

#[test]
fn points_across_a_road() {
    let t = common::ladder(10);
    let (rid, mid, dir) = rung(&t);
    let road = &t.roads()[rid];
    let right = DVec2::new(dir.y, -dir.x);
    let cases = [
        (
            1.0,
            Surface::Lane {
                lane: road.forward,
                dir,
            },
        ),
        (
            3.9,
            Surface::Lane {
                lane: road.forward,
                dir,
            },
        ),
        (
            -2.0,
            Surface::Lane {
                lane: road.backward,
                dir: -dir,
            },
        ),
        (4.5, Surface::Sidewalk),
        (-6.9, Surface::Sidewalk),
        (7.5, Surface::Offroad),
        (-30.0, Surface::Offroad),
    ];
    for (off, want) in cases {
        let got = t.surface_at(mid + right * off);
        match (got, want) {
            (Surface::Lane { lane: a, dir: da }, Surface::Lane { lane: b, dir: db }) => {
                assert_eq!(a, b, "offset {off}");
                assert!(da.distance(db) < 1e-9);
            }
            _ => assert_eq!(got, want, "offset {off}"),
        }
    }
    let hit = t.lane_at(mid + right * 2.5 + dir * 3.0).unwrap();
    assert_eq!(hit.lane, road.forward);
    assert!(
        (hit.projection.lateral + 0.5).abs() < 1e-9,
        "{:?}",
        hit.projection
    );
    let lane = t.lane(road.forward);
    let expect_s = lane.line.project(mid).s + 3.0;
    assert!((hit.projection.s - expect_s).abs() < 1e-9);
    assert!(t.lane_at(mid + right * 5.0).is_none());
}

#[test]
fn junction_squares_curbs_and_corners() {
    let t = common::ladder(10);
    for j in t.junctions() {
        assert_eq!(t.surface_at(j.centre), Surface::Junction(j.id));
        // The closed side of a T: road up to 4 m, then sidewalk, then lots.
        let open: Vec<DVec2> = j.arms.iter().map(|a| a.dir).collect();
        let closed = -open
            .iter()
            .find(|d| !open.contains(&-**d))
            .copied()
            .unwrap();
        assert_eq!(
            t.surface_at(j.centre + closed * 3.0),
            Surface::Junction(j.id)
        );
        assert_eq!(t.surface_at(j.centre + closed * 5.0), Surface::Sidewalk);
        assert_eq!(t.surface_at(j.centre + closed * 8.0), Surface::Offroad);
        // The curb fillet between the stem and an arm is road near its outer edge.
        let stem = -closed;
        let side = DVec2::new(stem.y, -stem.x);
        assert_eq!(
            t.surface_at(j.centre + (stem + side) * 4.3),
            Surface::Junction(j.id)
        );
        assert_eq!(
            t.surface_at(j.centre + (stem + side) * 6.5),
            Surface::Sidewalk
        );
        // Beyond the square the arm is an ordinary lane.
        assert!(matches!(
            t.surface_at(j.centre + stem * 9.0 + side * 2.0),
            Surface::Lane { .. }
        ));
    }
    // Bends carry directed lanes: no junction area there.
    let bend = t.roads().iter().find(|r| r.centre.len() > 2).unwrap();
    let mid = sim::geom::Polyline::new(bend.centre.clone());
    let p = mid.point_at(mid.length() / 2.0);
    assert!(matches!(
        t.surface_at(p + DVec2::new(0.3, 0.3)),
        Surface::Lane { .. }
    ));
}

#[test]
fn footprints_on_lane_against_traffic_and_off_road() {
    let t = common::ladder(10);
    let (_, mid, dir) = rung(&t);
    let right = DVec2::new(dir.y, -dir.x);
    let car = |c: DVec2, yaw: f64| OrientedBox {
        centre: c,
        yaw,
        half_extents: DVec2::new(2.25, 0.95),
    };
    let yaw = yaw_of(dir);
    let f = t.footprint_fractions(&car(mid + right * 2.0, yaw));
    assert_eq!((f.offroad, f.otherlane), (0.0, 0.0));
    let f = t.footprint_fractions(&car(mid + right * 2.0, yaw + std::f64::consts::PI));
    assert_eq!((f.offroad, f.otherlane), (0.0, 1.0));
    let f = t.footprint_fractions(&car(mid, yaw));
    assert!((f.otherlane - 0.5).abs() < 0.03, "{f:?}");
    let f = t.footprint_fractions(&car(mid + right * 4.0, yaw));
    assert!((f.offroad - 0.5).abs() < 0.03, "{f:?}");
    let f = t.footprint_fractions(&car(mid + right * 20.0, yaw));
    assert_eq!(f.offroad, 1.0);
    let j = &t.junctions()[0];
    let f = t.footprint_fractions(&car(j.centre, 0.3));
    assert_eq!(
        (f.offroad, f.otherlane),
        (0.0, 0.0),
        "junctions never count as the opposite lane"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Turning a car around swaps its own lane and the opposite lane, as
    /// long as it stands on the straight part of a road.
    #[test]
    fn turning_around_swaps_lanes(along in -25.0f64..25.0, across in -6.0f64..6.0, rel in -1.2f64..1.2) {
        let t = common::ladder(10);
        let (_, mid, dir) = rung(&t);
        let right = DVec2::new(dir.y, -dir.x);
        let b = OrientedBox { centre: mid + dir * along + right * across, yaw: yaw_of(dir) + rel, half_extents: DVec2::new(2.25, 0.95) };
        let turned = OrientedBox { yaw: b.yaw + std::f64::consts::PI, ..b };
        let (f, g) = (t.footprint_fractions(&b), t.footprint_fractions(&turned));
        for x in [f.offroad, f.otherlane, g.offroad, g.otherlane] {
            prop_assert!((0.0..=1.0).contains(&x));
        }
        prop_assert!((f.offroad - g.offroad).abs() < 1e-12);
        prop_assert!((f.otherlane + g.otherlane + f.offroad - 1.0).abs() < 1e-9);
    }

    /// Every point classified as a lane projects onto that lane within half
    /// a lane width, and its direction is the lane's.
    #[test]
    fn lane_hits_are_on_their_lane(x in -20.0f64..190.0, y in -100.0f64..20.0) {
        let t = common::ladder(10);
        if let Some(hit) = t.lane_at(DVec2::new(x, y)) {
            let lane = t.lane(hit.lane);
            prop_assert!(matches!(lane.kind, LaneKind::Road { .. }), "lane {} is a connector", lane.id);
            prop_assert!(hit.projection.distance <= t.lane_width() / 2.0 + 1e-6, "{:?}", hit.projection);
            prop_assert!(lane.line.direction_at(hit.projection.s).dot(hit.dir) > 0.99);
        }
    }
}
