//! The two waypoints the original expert reads off its route: a near one to
//! steer at and a far one to choose the speed by.
//!
//! CARLA's waypointer smooths the next seven 8.2 m graph nodes with a Bézier
//! curve and takes the point at 90 % of the list (a few metres ahead) for
//! steering and at 40 % (≈ 30 m ahead) for speed. Our route is already the
//! lane centre line with exact arcs, so the waypoints are points on it at
//! those distances ahead of the car's progress.

use glam::DVec2;

use crate::geom::{dir_of, wrap_angle, yaw_of};
use crate::route::Route;
use crate::world::World;

/// Steering look-ahead at standstill, m.
pub const STEER_LOOKAHEAD_MIN: f64 = 4.0;
/// Steering look-ahead added per m/s of speed, s.
pub const STEER_LOOKAHEAD_PER_MPS: f64 = 0.3;
/// Longest steering look-ahead, m.
pub const STEER_LOOKAHEAD_MAX: f64 = 8.0;
/// Speed waypoint distance ahead, m.
pub const SPEED_LOOKAHEAD: f64 = 22.0;

/// Waypoints ahead of the car, in the world frame, with their bearing from
/// the car's heading (positive to the left).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Waypoints {
    /// Where to steer.
    pub steer: DVec2,
    /// Bearing of the steering waypoint, rad.
    pub steer_angle: f64,
    /// Where the speed is chosen by.
    pub speed: DVec2,
    /// Bearing of the speed waypoint, rad.
    pub speed_angle: f64,
    /// Unit vector from the car to the steering waypoint (the original's
    /// `wp_vector`, which every intention angle is measured from).
    pub wp_vector: DVec2,
}

/// The waypoints of `route` for the ego at distance `progress` along it.
pub fn waypoints(world: &World, route: &Route, progress: f64) -> Waypoints {
    let Some(ego) = world.measurements().ego else {
        return Waypoints::default();
    };
    let ahead =
        (STEER_LOOKAHEAD_MIN + STEER_LOOKAHEAD_PER_MPS * ego.speed).min(STEER_LOOKAHEAD_MAX);
    let steer = extend(route, progress + ahead);
    let speed = extend(route, progress + SPEED_LOOKAHEAD);
    let bearing = |p: DVec2| {
        let v = p - ego.pos;
        if v.length() < 1e-6 {
            0.0
        } else {
            wrap_angle(yaw_of(v) - ego.yaw)
        }
    };
    let to_steer = steer - ego.pos;
    Waypoints {
        steer,
        steer_angle: bearing(steer),
        speed,
        speed_angle: bearing(speed),
        wp_vector: if to_steer.length() > 1e-6 {
            to_steer.normalize()
        } else {
            dir_of(ego.yaw)
        },
    }
}

/// The point at `s` along the route, continued straight past its end so the
/// car keeps a heading while it stops at the goal.
fn extend(route: &Route, s: f64) -> DVec2 {
    let len = route.length();
    if s <= len {
        route.line.point_at(s)
    } else {
        route.line.point_at(len) + route.line.direction_at(len) * (s - len)
    }
}
