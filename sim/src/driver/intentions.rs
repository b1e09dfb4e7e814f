//! Stop intentions: the original expert's speed factors for traffic lights,
//! vehicles and pedestrians (`obstacle_avoidance.py stop_for_agents`).
//!
//! Each is in [0, 1]: 1 = no reason to stop, 0 = stop now. SAM feeds the
//! raw values to its squeeze network, so they are kept as the original
//! computes them, not as its documentation describes them.
//!
//! Angles follow the original: the bearing of the agent measured from the
//! vector to the steering waypoint, positive to the *right* of the path (CARLA's
//! frame is left-handed; ours is not, so the sign is flipped here once).

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::Waypoints;
use crate::geom::{wrap_angle, yaw_of};
use crate::route::Route;
use crate::world::{CarSpec, LightState, World};

/// Stop intentions of one frame. Stored as a vector, the order is
/// `[traffic light, vehicle, pedestrian]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intentions {
    /// Traffic light factor.
    pub traffic_light: f64,
    /// Vehicle factor.
    pub vehicle: f64,
    /// Pedestrian factor.
    pub pedestrian: f64,
}

impl Default for Intentions {
    fn default() -> Self {
        Self {
            traffic_light: 1.0,
            vehicle: 1.0,
            pedestrian: 1.0,
        }
    }
}

impl Intentions {
    /// `[traffic light, vehicle, pedestrian]`.
    pub fn to_array(self) -> [f64; 3] {
        [self.traffic_light, self.vehicle, self.pedestrian]
    }

    /// From `[traffic light, vehicle, pedestrian]`.
    pub fn from_array(a: [f64; 3]) -> Self {
        Self {
            traffic_light: a[0],
            vehicle: a[1],
            pedestrian: a[2],
        }
    }

    /// The expert's speed factor: the strictest of the three.
    pub fn speed_factor(self) -> f64 {
        self.traffic_light.min(self.vehicle).min(self.pedestrian)
    }
}

/// Pedestrians: the far cone (`p_angle_hit` 0.15 rad, `p_dist_hit` 35 m).
pub const P_ANGLE_HIT: f64 = 0.15;
/// Pedestrians: far cone distance, m.
pub const P_DIST_HIT: f64 = 35.0;
/// Pedestrians: the emergency cone (`p_angle_eme` 0.5 rad, `p_dist_eme` 12 m).
pub const P_ANGLE_EME: f64 = 0.5;
/// Pedestrians: emergency distance, m.
pub const P_DIST_EME: f64 = 12.0;
/// Pedestrians: half-width of the corridor ahead that also counts as the
/// emergency cone (ours; see [`intentions`]), m.
pub const P_CORRIDOR: f64 = 2.5;
/// Pedestrians: how far ahead in time a walking person is also looked for, s.
pub const P_PREDICT_S: f64 = 1.5;
/// Vehicles: the lane-orientation agreement that makes a vehicle count, rad.
pub const V_SAME_LANE: f64 = 1.0;
/// Traffic lights: distance from the stop line at which the ramp starts, m.
pub const TL_RAMP_M: f64 = 38.0;
/// Traffic lights: the stop zone before the stop line, m.
pub const TL_STOP_ZONE_M: f64 = 3.0;
/// Traffic lights: the ramp's offset, so the ramp is `(d + 2) / 40` for the
/// original's `d / 40`. The original's `d` runs from the car's centre to the
/// pole, and the pole stands 3.6–7.8 m *before* our stop line (as CARLA's
/// stands 2.1–3.7 m before its junction area), so its car stops 6–10 m from
/// the pole and ours 4–10 m further on, level with the pole or past it: a
/// listed difference (README, "Why SAM stands at junctions"), not matched,
/// because it changes every label.
pub const TL_RAMP_OFFSET_M: f64 = 2.0;

/// The three intentions for the ego at distance `progress` along `route`;
/// the light rule stops `light_setback` m further before the line than its
/// stop zone (0 for the shipped networks' data).
pub fn intentions(
    world: &World,
    route: &Route,
    progress: f64,
    wp: &Waypoints,
    light_setback: f64,
) -> Intentions {
    let m = world.measurements();
    let Some(ego) = m.ego else {
        return Intentions::default();
    };
    let town = world.town();
    // Bearing from the waypoint vector, positive to the right (CARLA's sign).
    let angle = |p: DVec2| -> (f64, f64) {
        let v = p - ego.pos;
        (-wrap_angle(yaw_of(v) - yaw_of(wp.wp_vector)), v.length())
    };

    // Vehicles: those in a junction, or driving the ego's way.
    let ego_dir = yaw_of(route.line.direction_at(progress.clamp(0.0, route.length())));
    let mut vehicle: f64 = 1.0;
    for v in &m.vehicles {
        let in_junction = matches!(town.surface_at(v.pos), crate::town::Surface::Junction(_));
        if !in_junction && wrap_angle(v.yaw - ego_dir).abs() >= V_SAME_LANE {
            continue;
        }
        let (a, d) = angle(v.pos);
        let f = if -0.4 < a && a < 0.8 && d < 7.5 {
            0.0
        } else if (-0.1 < a && a < 0.2 && d < 30.0) || (-0.1 < a && a < 0.4 && d < 15.0) {
            d / 30.0
        } else {
            1.0
        };
        vehicle = vehicle.min(f);
    }

    // Pedestrians: only those on the road, not on sidewalks.
    let mut pedestrian: f64 = 1.0;
    for p in &m.pedestrians {
        if !town.surface_at(p.pos).is_road() {
            continue;
        }
        // Where the person is, and where they will be in a moment: CARLA's
        // autopilot is hit by people walking across its cones, ours looks
        // one step ahead along their walk (privileged, like the rest).
        let later = p.pos + crate::geom::dir_of(p.yaw) * p.speed * P_PREDICT_S;
        for q in [p.pos, later] {
            let (a, d) = angle(q);
            // Within a few metres the emergency cone is narrower than the
            // car: a person in the car's corridor counts as inside it.
            let rel = q - ego.pos;
            let along = rel.dot(wp.wp_vector);
            let corridor =
                along > 0.0 && along < P_DIST_EME && wp.wp_vector.perp_dot(rel).abs() < P_CORRIDOR;
            let f = if (a.abs() < P_ANGLE_EME && d < P_DIST_EME) || corridor {
                0.0
            } else if a.abs() < P_ANGLE_HIT && d < P_DIST_HIT {
                d / 70.0
            } else {
                1.0
            };
            pedestrian = pedestrian.min(f);
        }
    }

    Intentions {
        traffic_light: traffic_light(world, route, progress, light_setback),
        vehicle,
        pedestrian,
    }
}

/// The light rule. CARLA finds "the light of my lane" by matching the pole's
/// orientation against lane pixels near it; our town knows which approach
/// each light governs, so the light that counts is the one of the route's
/// next junction approach. The ramp (`d / 40` within 40 m) and the stop zone
/// (0 within 10 m of the pole) are kept, measured from the front bumper to
/// the stop line; a light already passed (the car is in the junction) no
/// longer counts, as CARLA's stops counting within 6 m of the pole. As in
/// the original, any light that is not green — yellow as much as red —
/// gives the ramp, however close the car is: the labels teach a network to
/// stop for yellow, and the controller brakes as hard as the car can when
/// the ramp asks for more than it has (a yellow that turned inside the
/// car's braking distance is crossed anyway; the judge counts those).
///
/// `setback` moves the ramp and the stop zone that far back from the line;
/// a car already inside the set-back stretch when the light stops being
/// green brakes at once, as one inside the stop zone does.
fn traffic_light(world: &World, route: &Route, progress: f64, setback: f64) -> f64 {
    let front = progress + CarSpec::default().size.0 / 2.0;
    let Some((i, &(start, _, _))) = route
        .crossings
        .iter()
        .enumerate()
        .find(|(_, c)| c.0 + 0.5 > front)
    else {
        return 1.0;
    };
    let d = start - front - setback;
    let Some(state) = route.approaches[i].and_then(|l| world.lights().approach_state(l)) else {
        return 1.0;
    };
    if state == LightState::Green {
        return 1.0;
    }
    if d < TL_STOP_ZONE_M {
        0.0
    } else if d < TL_RAMP_M {
        (d + TL_RAMP_OFFSET_M) / 40.0
    } else {
        1.0
    }
}
