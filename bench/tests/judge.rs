//! Every judging rule on scripted frames: measurements built by hand at
//! known places of Town01, fed to the judge one frame at a time.

use std::sync::Arc;

use bench::judge::{Class, End, Judge, Rules, count_rises, light_crossing};
use glam::DVec2;
use sim::world::{EgoState, Hit, LightState, Measurements};
use sim::{Surface, Town};

fn town01() -> Arc<Town> {
    Arc::new(Town::load(sim::assets::town_path("Town01")).unwrap())
}

fn rules() -> Rules {
    Rules {
        success_m: 2.0,
        timeout_s: 30.0,
        collisions_end: true,
    }
}

fn frame(t: f64, pos: DVec2, yaw: f64, speed: f64) -> Measurements {
    Measurements {
        time: t,
        ego: Some(EgoState {
            pos,
            yaw,
            speed,
            ..Default::default()
        }),
        ..Default::default()
    }
}

const FAR: DVec2 = DVec2::new(1.0e4, 1.0e4);

#[test]
fn arrival_at_1_9_m_but_not_at_2_1_m() {
    let town = town01();
    let goal = DVec2::new(100.0, 50.0);
    let mut j = Judge::new(rules(), goal);
    assert_eq!(
        j.frame(&town, &frame(0.1, goal + DVec2::new(2.1, 0.0), 0.0, 5.0)),
        None
    );
    assert_eq!(
        j.frame(&town, &frame(0.2, goal + DVec2::new(0.0, 1.9), 0.0, 5.0)),
        Some(End::Success)
    );
}

#[test]
fn timeout_after_the_limit_not_at_it() {
    let town = town01();
    let mut j = Judge::new(rules(), FAR);
    assert_eq!(j.frame(&town, &frame(30.0, DVec2::ZERO, 0.0, 0.0)), None);
    assert_eq!(
        j.frame(&town, &frame(30.1, DVec2::ZERO, 0.0, 0.0)),
        Some(End::Timeout)
    );
}

#[test]
fn a_collision_of_each_class_ends_the_episode() {
    let town = town01();
    for (hit, class) in [
        (Hit::Vehicle(0), Class::Vehicle),
        (Hit::Pedestrian(3), Class::Pedestrian),
        (Hit::Other, Class::Other),
    ] {
        let mut j = Judge::new(rules(), FAR);
        let mut m = frame(1.0, DVec2::ZERO, 0.0, 3.0);
        // A graze under the threshold does not end it…
        m.hits = vec![(hit, 1.2)];
        assert_eq!(j.frame(&town, &m), None, "{class:?}");
        // …a real contact does.
        m.hits = vec![(hit, 250.0)];
        assert_eq!(j.frame(&town, &m), Some(End::Collision(class)));
        assert!(j.intensity().vehicles + j.intensity().pedestrians + j.intensity().other > 250.0);
    }
    // Without `collisions_end` (CoRL2017) the episode goes on, and the
    // collision is counted.
    let mut j = Judge::new(
        Rules {
            collisions_end: false,
            ..rules()
        },
        FAR,
    );
    for k in 0..40 {
        let mut m = frame(0.1 * k as f64, DVec2::ZERO, 0.0, 3.0);
        if k == 15 {
            m.hits = vec![(Hit::Vehicle(1), 500.0)];
        }
        assert_eq!(j.frame(&town, &m), None);
    }
    assert_eq!(j.counts().vehicle_collisions, 1);
}

#[test]
fn contacts_while_the_ego_is_nearly_stopped_are_not_recorded() {
    // CARLA records nothing below 1 km/h: an NPC driving into a waiting
    // ego is not the ego's collision.
    let town = town01();
    let mut j = Judge::new(rules(), FAR);
    let mut m = frame(1.0, DVec2::ZERO, 0.0, 0.2);
    m.hits = vec![(Hit::Vehicle(0), 900.0)];
    assert_eq!(j.frame(&town, &m), None);
    assert_eq!(j.intensity().vehicles, 0.0);
}

/// A light of Town01 and the point `before` metres before the junction on
/// its approach lane, with the lane's heading.
fn before_light(town: &Town, before: f64) -> (usize, DVec2, f64) {
    for light in town.lights() {
        let lane = town.lane(light.approach);
        let line = &lane.line;
        // Walk back from the lane's end to the junction boundary.
        let mut s = line.length();
        while s > 0.0 && matches!(town.surface_at(line.point_at(s)), Surface::Junction(_)) {
            s -= 0.05;
        }
        let p = line.point_at(s - before);
        let d = line.direction_at(s - before);
        if light.pos.distance(p) < 6.0 && town.lane_at(p).is_some_and(|h| h.lane == light.approach)
        {
            return (light.id, p, d.y.atan2(d.x));
        }
    }
    panic!("no light with its post within 6 m of the point {before} m before its junction");
}

fn light_frames(state: LightState, at: f64) -> Vec<Measurements> {
    let town = town01();
    let (id, p, yaw) = before_light(&town, at);
    let dir = DVec2::new(yaw.cos(), yaw.sin());
    // Drive up to the stop line over 30 frames, at 1 m per frame, past the point.
    (0..30)
        .map(|k| {
            let mut m = frame(0.1 * k as f64, p - dir * (20.0 - k as f64), yaw, 10.0);
            m.lights = vec![LightState::Green; town.lights().len()];
            m.lights[id] = state;
            m
        })
        .collect()
}

fn crossings(frames: &[Measurements]) -> (u32, u32) {
    let town = town01();
    let mut j = Judge::new(rules(), FAR);
    for m in frames {
        assert_eq!(j.frame(&town, m), None);
    }
    let c = j.counts();
    (c.red_lights, c.green_lights)
}

#[test]
fn red_green_and_yellow_crossings_counted_once() {
    assert_eq!(crossings(&light_frames(LightState::Red, 4.0)), (1, 0));
    assert_eq!(crossings(&light_frames(LightState::Green, 4.0)), (0, 1));
    // Yellow counts as red, as in CARLA 0.8.4.
    assert_eq!(crossings(&light_frames(LightState::Yellow, 4.0)), (1, 0));
    let town = town01();
    let mut j = Judge::new(rules(), FAR);
    for m in &light_frames(LightState::Yellow, 4.0) {
        j.frame(&town, m);
    }
    assert_eq!(j.counts().yellow_lights, 1);
}

/// A car at 10 m/s (1 m per frame) driving through a junction whose light
/// turns yellow at frame `from` of the 30 (the crossing is registered at
/// frame 21 or 22, ≤ 3 m before the line): (yellow, unavoidable) counts.
fn yellow_from(from: usize) -> (u32, u32) {
    let town = town01();
    let id = before_light(&town, 4.0).0;
    let mut frames = light_frames(LightState::Green, 4.0);
    for m in &mut frames[from..] {
        m.lights[id] = LightState::Yellow;
    }
    let mut j = Judge::new(rules(), FAR);
    for m in &frames {
        j.frame(&town, m);
    }
    (j.counts().yellow_lights, j.counts().unavoidable_yellows)
}

#[test]
fn a_yellow_that_turned_inside_the_braking_distance_is_unavoidable() {
    // At 10 m/s the car needs 1 m (a frame to react) + 100 / (2 · 5.8) ≈
    // 9.6 m to stop. At the crossing frame its front is ≤ 0.75 m before
    // the line. Yellow 17 m before the crossing: it could have stopped.
    assert_eq!(yellow_from(5), (1, 0));
    // Yellow 2–3 m before the crossing: it could not.
    assert_eq!(yellow_from(19), (1, 1));
    // The onsets that were unavoidable: those less than ≈ 9.6 − 0.75 m
    // before the crossing frame, 8 to 10 of them (the crossing frame is
    // the first with the centre under 3 m from the junction).
    let unavoidable = (0..30).filter(|&k| yellow_from(k) == (1, 1)).count();
    assert!((8..=10).contains(&unavoidable), "{unavoidable}");
}

#[test]
fn the_crossing_zone_is_3_to_5_m_before_the_junction() {
    let town = town01();
    for (before, counted) in [(2.5, false), (3.5, true), (4.5, true), (5.5, false)] {
        let (id, p, yaw) = before_light(&town, before);
        let mut m = frame(1.0, p, yaw, 5.0);
        m.lights = vec![LightState::Green; town.lights().len()];
        m.lights[id] = LightState::Red;
        assert_eq!(
            light_crossing(&town, &m).is_some(),
            counted,
            "{before} m before the junction"
        );
    }
}

#[test]
fn a_car_waiting_in_the_zone_for_red_and_leaving_on_green_crossed_on_green() {
    let town = town01();
    let (id, p, yaw) = before_light(&town, 4.0);
    let dir = DVec2::new(yaw.cos(), yaw.sin());
    let mut j = Judge::new(rules(), FAR);
    let lights = |s: LightState| {
        let mut v = vec![LightState::Green; town.lights().len()];
        v[id] = s;
        v
    };
    // 60 frames waiting on red, inside the zone.
    for k in 0..60 {
        let mut m = frame(0.1 * k as f64, p, yaw, 0.0);
        m.lights = lights(LightState::Red);
        assert_eq!(j.frame(&town, &m), None);
    }
    assert_eq!(j.counts().red_lights, 0, "waiting is not crossing");
    // Green: it drives on, 1 m per frame.
    for k in 1..10 {
        let mut m = frame(6.0 + 0.1 * k as f64, p + dir * k as f64, yaw, 5.0);
        m.lights = lights(LightState::Green);
        j.frame(&town, &m);
    }
    assert_eq!((j.counts().red_lights, j.counts().green_lights), (0, 1));
}

#[test]
fn a_car_that_backs_out_of_the_zone_crossed_nothing() {
    let town = town01();
    let (id, p, yaw) = before_light(&town, 4.0);
    let dir = DVec2::new(yaw.cos(), yaw.sin());
    let mut j = Judge::new(rules(), FAR);
    for k in 0..10 {
        let mut m = frame(0.1 * k as f64, p - dir * (k as f64 * 0.5), yaw, 1.0);
        m.lights = vec![LightState::Red; town.lights().len()];
        m.lights[id] = LightState::Red;
        j.frame(&town, &m);
    }
    assert_eq!((j.counts().red_lights, j.counts().green_lights), (0, 0));
}

fn excursion(shares: &[f64], otherlane: bool) -> (u32, u32) {
    let town = town01();
    let mut j = Judge::new(rules(), FAR);
    for (k, &x) in shares.iter().enumerate() {
        let mut m = frame(0.1 * k as f64, DVec2::ZERO, 0.0, 5.0);
        let e = m.ego.as_mut().unwrap();
        if otherlane {
            e.otherlane = x;
        } else {
            e.offroad = x;
        }
        j.frame(&town, &m);
    }
    (j.counts().otherlane, j.counts().offroad)
}

#[test]
fn opposite_lane_and_off_road_excursions() {
    // A swerve: 0 → 0.6 of the footprint in 5 frames, back after 20.
    let mut swerve = vec![0.0; 20];
    swerve.extend((1..=5).map(|k| 0.12 * k as f64));
    swerve.extend(vec![0.6; 20]);
    swerve.extend(vec![0.0; 20]);
    assert_eq!(excursion(&swerve, true), (1, 0));
    // A short one under the threshold (0.35 < 0.4) is not counted.
    let shallow: Vec<f64> = swerve.iter().map(|x| x * 0.35 / 0.6).collect();
    assert_eq!(excursion(&shallow, true), (0, 0));
    // Off road has the lower 0.3 threshold: the shallow one counts there.
    assert_eq!(excursion(&shallow, false), (0, 1));
    // A slow drift (0.3 over 40 frames) never rises 0.4 within 10 frames.
    let drift: Vec<f64> = (0..80).map(|k| (k as f64 / 40.0 * 0.5).min(0.9)).collect();
    assert_eq!(excursion(&drift, true), (0, 0));
}

#[test]
fn count_rises_skips_after_each_count() {
    let x: Vec<f64> = (0..100).map(|k| if k >= 20 { 1.0 } else { 0.0 }).collect();
    assert_eq!(count_rises(&x, 0.5, 10, 20), 1);
    let saw: Vec<f64> = (0..200).map(|k| ((k / 25) % 2) as f64).collect();
    assert_eq!(count_rises(&saw, 0.5, 10, 20), 4);
}
