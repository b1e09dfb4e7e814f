//! The expert's controller (`controllers.py` and pid-controller 0.2.0):
//! speed target from the speed waypoint's bearing, scaled by the stop
//! intentions, tracked by the original PID; steering at the near waypoint.

use crate::driver::Intentions;
use crate::driver::{Driver, EpisodeInfo, Observation};
use crate::route::Command;
use crate::world::{CarSpec, Control, FRAME_DT};

/// Cruise speed, km/h.
pub const TARGET_SPEED_KMH: f64 = 36.0;
/// Speed before a gentle bend (speed waypoint bearing 0.1..0.5 rad), km/h.
pub const BEND_SPEED_KMH: f64 = 20.0;
/// Speed before a sharp bend, km/h.
pub const TURN_SPEED_KMH: f64 = 15.0;
/// Throttle cap.
pub const THROTTLE_MAX: f64 = 0.75;
/// PID proportional gain.
pub const PID_P: f64 = 0.25;
/// PID "integral" gain: the original adds `err · dt` of this call only, with
/// no accumulated integral; `dt` is its wall-clock call interval, here the
/// simulated frame.
pub const PID_I: f64 = 0.20;

/// The rule-based expert: a [`Driver`] with privileged access.
#[derive(Clone, Debug)]
pub struct Expert {
    spec: CarSpec,
    /// The last frame's intentions and speed target (km/h), for recording.
    pub last: (Intentions, f64),
}

impl Default for Expert {
    fn default() -> Self {
        Self {
            spec: CarSpec::default(),
            last: (Intentions::default(), 0.0),
        }
    }
}

impl Expert {
    /// The speed target in km/h for a speed-waypoint bearing and a speed factor.
    pub fn target_speed(speed_angle: f64, factor: f64) -> f64 {
        let base = if speed_angle.abs() < 0.1 {
            TARGET_SPEED_KMH
        } else if speed_angle.abs() < 0.5 {
            BEND_SPEED_KMH
        } else {
            TURN_SPEED_KMH
        };
        base * factor.clamp(0.0, 1.0)
    }

    /// Throttle and brake to go from `v_kmh` towards `target_kmh`.
    pub fn pedals(target_kmh: f64, v_kmh: f64) -> (f64, f64) {
        let err = target_kmh - v_kmh;
        let g = -PID_P * err - PID_I * err * FRAME_DT;
        let throttle = (-1.3 * g).clamp(0.0, THROTTLE_MAX);
        let mut brake = if g > 0.5 { (0.35 * g).min(1.0) } else { 0.0 };
        // Told to stop and nearly stopped: hold the car. The original's PID
        // stops braking below ≈ 2 km/h and lets CARLA's car roll to rest.
        if target_kmh <= 0.0 && v_kmh < 2.0 {
            brake = 1.0;
        }
        (throttle, brake)
    }
}

impl Driver for Expert {
    fn reset(&mut self, _episode: &EpisodeInfo) {
        self.last = (Intentions::default(), 0.0);
    }

    fn act(&mut self, obs: &Observation, _command: Command) -> Control {
        // Steering: pure pursuit at the near waypoint for our car's
        // wheelbase and steering lock. The original's `0.7 · angle` is the
        // same law linearised for CARLA's car, whose wheels turn 70°.
        let ld = (obs.waypoints.steer
            - obs
                .world
                .measurements()
                .ego
                .map_or_else(Default::default, |e| e.pos))
        .length()
        .max(1.0);
        let wheel = (2.0 * self.spec.wheelbase * obs.waypoints.steer_angle.sin() / ld).atan();
        let steer = (wheel / self.spec.max_steer).clamp(-1.0, 1.0);
        let target = Self::target_speed(obs.waypoints.speed_angle, obs.intentions.speed_factor());
        let (throttle, brake) = Self::pedals(target, obs.speed * 3.6);
        self.last = (obs.intentions, target);
        Control {
            steer,
            throttle,
            brake,
        }
    }
}
