//! The expert's stop intentions on scripted scenes in Town01, its
//! controller, and its noise injection.

mod common;

use sim::driver::Driver;
use sim::driver::{Intentions, intentions, waypoints};
use sim::expert::Expert;
use sim::route::{Route, plan};
use sim::town::Town;
use sim::world::{Control, LightState, World};

/// A lit approach lane at least 60 m long, the light on it, and a route
/// from `back` metres before its stop line through the junction.
fn lit_approach(t: &Town, back: f64) -> (usize, usize, f64, Route) {
    let light = t
        .lights()
        .iter()
        .find(|l| t.lane(l.approach).length() > 60.0)
        .expect("Town01 has long lit approaches");
    let lane = light.approach;
    let len = t.lane(lane).length();
    let connector = t.lane(lane).successors[0];
    let after = t.lane(connector).successors[0];
    let route = plan(t, (lane, len - back), (after, 15.0)).unwrap();
    (light.id, lane, len - back, route)
}

/// A straight two-lane road over 100 m long, its forward lane, a route
/// along that lane, and the road-centre distance of the lane's point at `s`
/// (what [`World::add_crossing_pedestrian`] takes).
fn crossing_scene(t: &Town) -> (&sim::town::Road, usize, Route, impl Fn(f64) -> f64 + '_) {
    let road = t
        .roads()
        .iter()
        .find(|r| r.centre.len() == 2 && r.centre[0].distance(r.centre[1]) > 100.0)
        .unwrap();
    let lane = road.forward;
    let route = plan(t, (lane, 5.0), (lane, 95.0)).unwrap();
    let centre = sim::geom::Polyline::new(road.centre.clone());
    let along = move |s: f64| centre.project(t.lane(lane).line.point_at(s)).s;
    (road, lane, route, along)
}

fn intent(w: &World, route: &Route) -> Intentions {
    intent_with_setback(w, route, 0.0)
}

/// The intentions with the light rule's stop point set back `setback` m.
fn intent_with_setback(w: &World, route: &Route, setback: f64) -> Intentions {
    let e = w.measurements().ego.unwrap();
    let progress = route.line.project(e.pos).s;
    let wp = waypoints(w, route, progress);
    intentions(w, route, progress, &wp, setback)
}

#[test]
fn red_light_ahead_ramps_then_stops() {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    let (light, lane, s, route) = lit_approach(&t, 20.0);
    common::start_on(&mut w, lane, s, 0.0);
    w.hold_light(light, Some(LightState::Red));
    let i = intent(&w, &route);
    // Front bumper 20 − 2.25 m before the line: (d + 2) / 40.
    assert!(
        (i.traffic_light - (17.75 + 2.0) / 40.0).abs() < 0.02,
        "{i:?}"
    );
    assert_eq!((i.vehicle, i.pedestrian), (1.0, 1.0));
    // In the stop zone: stop now.
    let (_, _, s, route) = lit_approach(&t, 4.0);
    common::start_on(&mut w, lane, s, 0.0);
    assert_eq!(intent(&w, &route).traffic_light, 0.0);
    // Far away: no reason yet.
    let (_, _, s, route) = lit_approach(&t, 55.0);
    common::start_on(&mut w, lane, s, 0.0);
    assert_eq!(intent(&w, &route).traffic_light, 1.0);
}

#[test]
fn a_set_back_stop_point_moves_the_ramp_and_the_zone_back() {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    let (light, lane, s, route) = lit_approach(&t, 33.0);
    common::start_on(&mut w, lane, s, 0.0);
    w.hold_light(light, Some(LightState::Red));
    // 33 m before the line with a 13 m setback is 20 m before the stop point.
    let i = intent_with_setback(&w, &route, 13.0).traffic_light;
    assert!((i - (17.75 + 2.0) / 40.0).abs() < 0.02, "{i}");
    // Between the set-back point and the line: stop now, as in the zone.
    let (_, _, s, route) = lit_approach(&t, 10.0);
    common::start_on(&mut w, lane, s, 0.0);
    assert_eq!(intent_with_setback(&w, &route, 13.0).traffic_light, 0.0);
    assert!(intent_with_setback(&w, &route, 0.0).traffic_light > 0.0);
    // A green light never stops, set back or not.
    w.hold_light(light, Some(LightState::Green));
    assert_eq!(intent_with_setback(&w, &route, 13.0).traffic_light, 1.0);
}

#[test]
fn green_light_and_other_approaches_do_not_stop() {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    let (light, lane, s, route) = lit_approach(&t, 15.0);
    common::start_on(&mut w, lane, s, 0.0);
    w.hold_light(light, Some(LightState::Green));
    // Every other light of the junction red: they are not ours.
    let j = t.lights()[light].junction;
    for other in t
        .lights_of(j)
        .map(|l| l.id)
        .filter(|&id| id != light)
        .collect::<Vec<_>>()
    {
        w.hold_light(other, Some(LightState::Red));
    }
    assert_eq!(intent(&w, &route).traffic_light, 1.0);
    // Ours red: now it counts.
    w.hold_light(light, Some(LightState::Red));
    assert!(intent(&w, &route).traffic_light < 1.0);
}

#[test]
fn yellow_is_a_stop_like_red_however_close() {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    for back in [20.0, 8.0] {
        let (light, lane, s, route) = lit_approach(&t, back);
        // Fast (10 m/s, inside the braking distance at 8 m) or standing:
        // the original's light intention is the same for yellow and red.
        for speed in [10.0, 0.0] {
            common::start_on(&mut w, lane, s, speed);
            w.hold_light(light, Some(LightState::Red));
            let red = intent(&w, &route).traffic_light;
            w.hold_light(light, Some(LightState::Yellow));
            let yellow = intent(&w, &route).traffic_light;
            assert!(yellow < 1.0, "back {back}, speed {speed}: {yellow}");
            assert_eq!(yellow, red, "back {back}, speed {speed}");
        }
    }
}

#[test]
fn expert_brakes_fully_for_a_yellow_at_speed() {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    let (light, lane, s, route) = lit_approach(&t, 14.0);
    common::start_on(&mut w, lane, s, 10.0);
    w.hold_light(light, Some(LightState::Yellow));
    let c = expert_acts(&mut Expert::default(), &w, &route);
    assert_eq!((c.throttle, c.brake), (0.0, 1.0), "{c:?}");
}

/// The expert's control for the car where it is on `route`.
fn expert_acts(expert: &mut Expert, w: &World, route: &Route) -> Control {
    let e = w.measurements().ego.unwrap();
    let progress = route.line.project(e.pos).s;
    let wp = waypoints(w, route, progress);
    let obs = sim::driver::Observation {
        speed: e.speed,
        camera: None,
        intentions: intentions(w, route, progress, &wp, 0.0),
        waypoints: wp,
        world: w,
    };
    expert.act(&obs, route.command_at(progress))
}

/// Drives the expert for `frames` from `back` m before the line at
/// `speed`, the light held at `state`; the front bumper's final gap to the
/// stop line (negative: past it) and the car's final state.
fn drive_up_to(
    back: f64,
    speed: f64,
    state: LightState,
    frames: usize,
) -> (f64, sim::world::EgoState) {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    let (light, lane, s, route) = lit_approach(&t, back);
    common::start_on(&mut w, lane, s, speed);
    w.hold_light(light, Some(state));
    let mut expert = Expert::default();
    for _ in 0..frames {
        let c = expert_acts(&mut expert, &w, &route);
        w.step(c);
    }
    let e = w.measurements().ego.unwrap();
    let progress = route.line.project(e.pos).s;
    (route.crossings[0].0 - (progress + 2.25), e)
}

#[test]
fn expert_stops_for_a_yellow_it_can_stop_for() {
    // 14 m before the line at 36 km/h: full braking stops in ≈ 8.5 m.
    let (gap, e) = drive_up_to(14.0 + 2.25, 10.0, LightState::Yellow, 80);
    assert!(
        e.speed < 0.05 && gap > 0.0,
        "gap {gap:.2} m, speed {:.2}",
        e.speed
    );
    // 4 m before it at 36 km/h it cannot: it brakes, and is past the line.
    let (gap, _) = drive_up_to(4.0 + 2.25, 10.0, LightState::Yellow, 30);
    assert!(gap < 0.0, "gap {gap:.2} m");
}

#[test]
fn stopped_car_ahead() {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    let lane = common::straight_lane(&t);
    let route = plan(&t, (lane, 5.0), (lane, 75.0)).unwrap();
    w.add_parked_vehicle(lane, 50.0);
    common::start_on(&mut w, lane, 5.0, 0.0);
    assert_eq!(intent(&w, &route).vehicle, 1.0, "45 m ahead: no reason yet");
    for (at, want) in [(25.0, 25.0 / 30.0), (32.0, 18.0 / 30.0), (44.0, 0.0)] {
        common::start_on(&mut w, lane, at, 0.0);
        let v = intent(&w, &route).vehicle;
        assert!(
            (v - want).abs() < 0.02,
            "{} m ahead: want {want}, got {v}",
            50.0 - at
        );
    }
    // Behind the ego it does not count.
    common::start_on(&mut w, lane, 60.0, 0.0);
    assert_eq!(intent(&w, &route).vehicle, 1.0);
}

#[test]
fn pedestrian_stepping_onto_the_road_ahead() {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    let (road, lane, route, along) = crossing_scene(&t);
    common::start_on(&mut w, lane, 20.0, 0.0);
    // On its sidewalk, beside the road: no reason to stop.
    let p = w.add_crossing_pedestrian(road.id, along(30.0), -1.0);
    assert_eq!(intent(&w, &route).pedestrian, 1.0, "still on the sidewalk");
    // Let them walk onto the lane (the ego is held by its brakes).
    let mut seen = 1.0f64;
    for _ in 0..60 {
        w.step(Control {
            brake: 1.0,
            ..Control::default()
        });
        let ped = w.measurements().pedestrians[p];
        if t.surface_at(ped.pos).is_road() {
            seen = seen.min(intent(&w, &route).pedestrian);
        }
    }
    assert_eq!(seen, 0.0, "a person on the road 10 m ahead means stop");
}

#[test]
fn a_pedestrian_about_to_walk_into_the_path_counts_already() {
    let t = common::town01();
    let mut w = common::empty_world(&t);
    let (road, lane, route, along) = crossing_scene(&t);
    common::start_on(&mut w, lane, 20.0, 0.0);
    // 9 m ahead, crossing from the far side: on the road they are 6 m to the
    // ego's left (0.58 rad), 1.5 s later 4 m (0.42 rad).
    let p = w.add_crossing_pedestrian(road.id, along(29.0), 1.0);
    // Walk them onto the far lane, where neither cone reaches yet.
    let mut before_cone = None;
    for _ in 0..80 {
        w.step(Control {
            brake: 1.0,
            ..Control::default()
        });
        let ped = w.measurements().pedestrians[p];
        let e = w.measurements().ego.unwrap();
        let rel = ped.pos - e.pos;
        let bearing = sim::geom::wrap_angle(sim::geom::yaw_of(rel) - e.yaw).abs();
        if t.surface_at(ped.pos).is_road() && bearing > 0.5 {
            before_cone = Some(intent(&w, &route).pedestrian);
            break;
        }
    }
    // Outside the 0.5 rad cone now, inside it 1.5 s on: stop already.
    assert_eq!(before_cone, Some(0.0));
}

#[test]
fn expert_drives_a_route_and_stops_for_a_red_light() {
    let (gap, e) = drive_up_to(50.0, 0.0, LightState::Red, 300);
    assert!(e.speed < 0.05, "stopped, speed {}", e.speed);
    assert!(
        (0.0..5.0).contains(&gap),
        "stopped {gap:.2} m before the line"
    );
    assert!(e.otherlane < 0.01 && e.offroad < 0.01);
}

#[test]
fn pedals_follow_the_original_pid() {
    // 2 km/h under target: throttle 1.3 · 0.27 · 2.
    let (t, b) = Expert::pedals(36.0, 34.0);
    assert!((t - 0.702).abs() < 1e-9 && b == 0.0);
    // Far over target: full brake, no throttle.
    assert_eq!(Expert::pedals(0.0, 36.0), (0.0, 1.0));
    // Throttle cap.
    assert_eq!(Expert::pedals(36.0, 0.0).0, 0.75);
    // Told to stop and nearly stopped: the brake holds (the original's PID
    // would let go under 2 km/h).
    assert_eq!(Expert::pedals(0.0, 1.0), (0.0, 1.0));
    // Slightly slow with a target: no brake.
    assert_eq!(Expert::pedals(5.0, 1.0).1, 0.0);
    // Speed targets by bend sharpness.
    assert_eq!(Expert::target_speed(0.05, 1.0), 36.0);
    assert_eq!(Expert::target_speed(0.3, 1.0), 20.0);
    assert_eq!(Expert::target_speed(0.8, 0.5), 7.5);
}

#[test]
fn noise_hits_about_a_fifth_of_episodes_each_way() {
    use sim::expert::EpisodeNoise;
    use sim::world::{Purpose, stream};
    let (mut lat, mut lon) = (0, 0);
    for seed in 0..2000u64 {
        let n = EpisodeNoise::new(stream(seed, Purpose::Noise));
        let (a, b) = n.kinds();
        lat += a as usize;
        lon += b as usize;
    }
    // randint(0, 101) < 20: 20 / 102.
    for k in [lat, lon] {
        assert!((330..460).contains(&k), "{k} of 2000");
    }
    // A noisy episode perturbs the control within a minute, and not always.
    let seed = (0..200u64)
        .find(|&s| EpisodeNoise::new(stream(s, Purpose::Noise)).kinds().0)
        .unwrap();
    let mut n = EpisodeNoise::new(stream(seed, Purpose::Noise));
    let c = Control {
        steer: 0.0,
        throttle: 0.5,
        brake: 0.0,
    };
    let changed = (0..600)
        .filter(|i| n.apply(c, *i as f64 * 0.1, 30.0).steer != 0.0)
        .count();
    assert!(
        changed > 0 && changed < 600,
        "{changed} of 600 frames noisy"
    );
}
