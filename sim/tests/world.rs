//! The world: ego dynamics, lights, collisions, footprints, spawning,
//! traffic health and determinism.

mod common;

use std::hash::{Hash, Hasher};
use std::sync::Arc;

use glam::DVec2;
use sim::Town;
use sim::geom::{OrientedBox, Polyline, dir_of, yaw_of};
use sim::town::{LaneKind, Surface};
use sim::world::{
    Control, GREEN_S, Hit, LightState, Lights, Monitor, Scenario, World, WorldError, YELLOW_S,
};

fn town() -> Arc<Town> {
    Arc::new(Town::load(sim::assets::town_path("Town01")).unwrap())
}

fn world(
    t: &Arc<Town>,
    vehicles: usize,
    pedestrians: usize,
    seed: u64,
    ego: Option<usize>,
) -> World {
    World::new(Scenario {
        town: t.clone(),
        weather: 1,
        vehicles,
        pedestrians,
        seed,
        ego,
    })
    .unwrap()
}

const THROTTLE: Control = Control {
    steer: 0.0,
    throttle: 1.0,
    brake: 0.0,
};
const BRAKE: Control = Control {
    steer: 0.0,
    throttle: 0.0,
    brake: 1.0,
};

#[test]
fn ego_accelerates_and_stops_within_range() {
    let t = town();
    let mut w = world(&t, 0, 0, 1, Some(0));
    let lane = common::straight_lane(&t);
    common::start_on(&mut w, lane, 5.0, 0.0);
    let mut frames = 0;
    while w.step(THROTTLE).ego.unwrap().speed < 10.0 {
        frames += 1;
        assert!(frames < 100);
    }
    let secs = frames as f64 * 0.1;
    assert!((4.0..=6.0).contains(&secs), "0 → 36 km/h in {secs:.1} s");
    let from = w.measurements().ego.unwrap().pos;
    while w.step(BRAKE).ego.unwrap().speed > 0.0 {}
    let e = w.measurements().ego.unwrap();
    let d = e.pos.distance(from);
    assert!((8.0..=11.5).contains(&d), "36 km/h → 0 in {d:.1} m");
    eprintln!("measured: 0 → 36 km/h in {secs:.1} s, 36 km/h → 0 in {d:.1} m");
    assert_eq!((e.otherlane, e.offroad), (0.0, 0.0));
    assert_eq!(
        w.measurements().collisions.other + w.measurements().collisions.vehicles,
        0.0
    );
}

#[test]
fn lights_cycle_one_approach_at_a_time() {
    let t = town();
    let mut lights = Lights::new(&t, 3);
    let cycle = 3.0 * (GREEN_S + YELLOW_S);
    let steps = (cycle * 10.0).round() as usize;
    let mut green = vec![0usize; t.lights().len()];
    let mut yellow = vec![0usize; t.lights().len()];
    for k in 0..steps {
        lights.update(k as f64 * 0.1 + 0.05);
        for j in t.junctions() {
            let lit = t
                .lights_of(j.id)
                .filter(|l| lights.states()[l.id] != LightState::Red)
                .count();
            assert_eq!(lit, 1, "exactly one approach of junction {} may go", j.id);
        }
        for (i, s) in lights.states().iter().enumerate() {
            match s {
                LightState::Green => green[i] += 1,
                LightState::Yellow => yellow[i] += 1,
                LightState::Red => {}
            }
        }
    }
    assert!(green.iter().all(|&g| g == 100), "{green:?}");
    assert!(yellow.iter().all(|&y| y == 30), "{yellow:?}");
    let l = &t.lights()[0];
    assert_eq!(lights.approach_state(l.approach), Some(lights.states()[0]));
    assert_eq!(lights.light_of(l.approach), Some(0));
}

#[test]
fn driving_into_a_parked_car_is_a_vehicle_collision() {
    let t = town();
    let mut w = world(&t, 0, 0, 1, Some(0));
    let lane = common::straight_lane(&t);
    common::start_on(&mut w, lane, 10.0, 0.0);
    let parked = w.add_parked_vehicle(lane, 45.0);
    let mut hit = false;
    for _ in 0..100 {
        let m = w.step(THROTTLE);
        hit |= m
            .hits
            .iter()
            .any(|(h, i)| *h == Hit::Vehicle(parked) && *i > 0.0);
    }
    let c = w.measurements().collisions;
    assert!(hit && c.vehicles > 0.0, "{c:?}");
    assert_eq!((c.pedestrians, c.other), (0.0, 0.0));
}

#[test]
fn hitting_a_crossing_pedestrian_is_a_pedestrian_collision_and_stops_it() {
    let t = town();
    let mut w = world(&t, 0, 0, 1, Some(0));
    let lane = common::straight_lane(&t);
    let LaneKind::Road { road, .. } = t.lane(lane).kind else {
        unreachable!()
    };
    common::start_on(&mut w, lane, 10.0, 8.0);
    let ahead = t.lane(lane).line.point_at(30.0);
    let s_road = Polyline::new(t.roads()[road].centre.clone())
        .project(ahead)
        .s;
    let forward = t.roads()[road].forward == lane;
    // Start on the sidewalk beside our own lane and walk across it.
    let ped = w.add_crossing_pedestrian(road, s_road, if forward { -1.0 } else { 1.0 });
    let mut hit_at = None;
    for _ in 0..60 {
        let m = w.step(Control {
            throttle: 0.5,
            ..Control::default()
        });
        if hit_at.is_none() && m.hits.iter().any(|(h, _)| *h == Hit::Pedestrian(ped)) {
            hit_at = Some(m.pedestrians[ped].pos);
        }
    }
    let c = w.measurements().collisions;
    assert!(c.pedestrians > 0.0, "{c:?}");
    assert_eq!(c.other, 0.0);
    let p = w.measurements().pedestrians[ped];
    assert_eq!(p.speed, 0.0, "a hit pedestrian stops");
    assert!(p.pos.distance(hit_at.unwrap()) < 0.2);
}

#[test]
fn driving_into_a_building_is_an_other_collision() {
    let t = town();
    let mut w = world(&t, 0, 0, 1, Some(0));
    let b = &t.scenery().buildings[0];
    let n = dir_of(b.yaw).perp();
    let clear = |p: DVec2| {
        t.scenery().buildings.iter().all(|o| {
            !OrientedBox {
                centre: o.centre,
                yaw: o.yaw,
                half_extents: o.size / 2.0 + 3.0,
            }
            .contains(p)
                || std::ptr::eq(o, b)
        })
    };
    let side = if clear(b.centre + n * (b.size.y / 2.0 + 6.0)) {
        1.0
    } else {
        -1.0
    };
    let start = b.centre + n * side * (b.size.y / 2.0 + 6.0);
    w.teleport_ego(start, yaw_of(-n * side), 0.0);
    for _ in 0..50 {
        w.step(THROTTLE);
    }
    let c = w.measurements().collisions;
    assert!(c.other > 0.0, "{c:?}");
    assert_eq!((c.vehicles, c.pedestrians), (0.0, 0.0));
    let e = w.measurements().ego.unwrap();
    let fp = OrientedBox {
        centre: b.centre,
        yaw: b.yaw,
        half_extents: b.size / 2.0,
    };
    assert!(!fp.contains(e.pos), "the building stops the car");
}

#[test]
fn lane_change_and_sidewalk_excursion_show_in_the_fractions() {
    let t = town();
    let lane = common::straight_lane(&t);
    let mut w = world(&t, 0, 0, 1, Some(0));
    common::start_on(&mut w, lane, 10.0, 6.0);
    let mut most = 0.0f64;
    for _ in 0..30 {
        let m = w.step(Control {
            steer: 0.08,
            throttle: 0.3,
            brake: 0.0,
        });
        most = most.max(m.ego.unwrap().otherlane);
        assert_eq!(m.ego.unwrap().offroad, 0.0);
    }
    assert!(
        most > 0.4,
        "drifting left crosses into the opposite lane: {most}"
    );
    let mut w = world(&t, 0, 0, 1, Some(0));
    common::start_on(&mut w, lane, 10.0, 6.0);
    let mut most = 0.0f64;
    for _ in 0..30 {
        let m = w.step(Control {
            steer: -0.08,
            throttle: 0.3,
            brake: 0.0,
        });
        most = most.max(m.ego.unwrap().offroad);
        assert_eq!(m.ego.unwrap().otherlane, 0.0);
    }
    assert!(most > 0.3, "drifting right climbs the sidewalk: {most}");
}

#[test]
fn dense_spawning_has_no_overlaps() {
    let t = town();
    let w = world(&t, 100, 250, 5, Some(10));
    let m = w.measurements();
    let e = m.ego.unwrap();
    let mut boxes: Vec<OrientedBox> = m.vehicles.iter().map(|v| v.footprint()).collect();
    boxes.push(OrientedBox {
        centre: e.pos,
        yaw: e.yaw,
        half_extents: DVec2::new(2.25, 0.95),
    });
    for (i, a) in boxes.iter().enumerate() {
        assert!(matches!(t.surface_at(a.centre), Surface::Lane { .. }));
        for b in &boxes[i + 1..] {
            assert!(!a.overlaps(b));
        }
    }
    assert_eq!(m.pedestrians.len(), 250);
    for (i, p) in m.pedestrians.iter().enumerate() {
        assert_eq!(t.surface_at(p.pos), Surface::Sidewalk);
        for q in &m.pedestrians[i + 1..] {
            assert!(p.pos.distance(q.pos) >= 1.0);
        }
    }
}

#[test]
fn bad_scenarios_are_refused() {
    let t = town();
    let too_many = World::new(Scenario {
        town: t.clone(),
        weather: 1,
        vehicles: 152,
        pedestrians: 0,
        seed: 1,
        ego: Some(0),
    });
    assert!(matches!(
        too_many,
        Err(WorldError::TooManyVehicles { asked: 152, .. })
    ));
    let no_spawn = World::new(Scenario {
        town: t.clone(),
        weather: 1,
        vehicles: 0,
        pedestrians: 0,
        seed: 1,
        ego: Some(152),
    });
    assert_eq!(
        no_spawn.err().unwrap().to_string(),
        "Town01 has 152 spawn points, there is no spawn point 152 for the ego"
    );
    assert!(
        World::new(Scenario {
            town: t,
            weather: 15,
            vehicles: 0,
            pedestrians: 0,
            seed: 1,
            ego: None
        })
        .is_err()
    );
}

fn run_hash(t: &Arc<Town>) -> u64 {
    let mut w = world(t, 100, 250, 7, Some(20));
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for k in 0..1000 {
        let c = Control {
            steer: ((k as f64) * 0.05).sin() * 0.3,
            throttle: 0.5,
            brake: if k % 97 < 10 { 1.0 } else { 0.0 },
        };
        let m = w.step(c);
        let e = m.ego.unwrap();
        for x in [
            e.pos.x,
            e.pos.y,
            e.yaw,
            e.speed,
            e.offroad,
            e.otherlane,
            m.collisions.vehicles,
            m.collisions.pedestrians,
            m.collisions.other,
        ] {
            x.to_bits().hash(&mut h);
        }
        for a in m.vehicles.iter().chain(&m.pedestrians) {
            a.pos.x.to_bits().hash(&mut h);
            a.pos.y.to_bits().hash(&mut h);
            a.speed.to_bits().hash(&mut h);
        }
        for l in &m.lights {
            (*l as u8).hash(&mut h);
        }
    }
    h.finish()
}

#[test]
fn same_seed_same_bits_in_any_thread_pool() {
    let t = town();
    let a = run_hash(&t);
    let b = run_hash(&t);
    assert_eq!(a, b);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let c = pool.install(|| run_hash(&t));
    assert_eq!(a, c);
    let other = world(&t, 100, 250, 8, Some(20)).measurements().vehicles[0].pos;
    assert_ne!(
        other,
        world(&t, 100, 250, 7, Some(20)).measurements().vehicles[0].pos,
        "seeds matter"
    );
}

/// Two minutes of dense Town01 without an ego: traffic keeps moving, nobody
/// walks into a building, NPC vehicles do not crash into each other.
#[test]
fn dense_traffic_stays_healthy() {
    let t = town();
    let mut w = world(&t, 100, 250, 1, None);
    let mut mon = Monitor::default();
    for _ in 0..1200 {
        w.step(Control::default());
        mon.observe(&w);
    }
    let r = mon.report();
    assert!(r.min_moved_share >= 0.9, "{r:?}");
    assert_eq!(r.pedestrians_in_buildings, 0);
    assert!(r.npc_collisions <= 1, "{r:?}");
    assert!(r.npc_km > 10.0, "{r:?}");
}
