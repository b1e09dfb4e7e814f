//! The ego car's dynamics: a kinematic bicycle for yaw, and forces for speed.
//!
//! Constants model a 1.5 t compact car: 2.7 m wheelbase, 35° maximum wheel
//! angle reached at 1.4 rad/s (full lock in 0.25 s, so steering never jumps),
//! 3.6 kN of drive force at full throttle (0 → 36 km/h in ≈ 5.6 s), 7.5 kN of
//! brake force (36 km/h → 0 in ≈ 8.5 m), rolling resistance 0.012·m·g,
//! aerodynamic drag 0.40·v² and a drivetrain drag of 140 N per m/s (the
//! engine braking of a car in gear). No reverse gear: speed never goes below zero.
//!
//! The drivetrain drag is what makes throttle set a speed rather than an
//! acceleration, as in CARLA 0.8.4, whose car reaches about 14 km/h at a
//! steady throttle of 0.2 and holds a town speed near 0.5 (ours: 15 and
//! 42 km/h), and slows by about 1 m/s² at town speed when the throttle is
//! released (ours: 1.1 m/s² at 36 km/h). Without it a car at a steady 0.2
//! would run up past 100 km/h and coast almost without slowing, so a
//! driver imitating the expert's throttle integrates every small error
//! into its speed and can only slow down by braking.
//! The physics engine then resolves contacts with this motion as the car's
//! velocity, and the speed it ends up with is read back.

use serde::{Deserialize, Serialize};

/// What a driver asks of the car each frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Control {
    /// Steering in [−1, 1]; positive turns left.
    pub steer: f64,
    /// Throttle in [0, 1].
    pub throttle: f64,
    /// Brake in [0, 1].
    pub brake: f64,
}

impl Control {
    /// The control clamped to its valid ranges (NaN becomes 0).
    pub fn clamped(self) -> Self {
        let c = |x: f64, lo: f64| if x.is_nan() { 0.0 } else { x.clamp(lo, 1.0) };
        Self {
            steer: c(self.steer, -1.0),
            throttle: c(self.throttle, 0.0),
            brake: c(self.brake, 0.0),
        }
    }
}

/// Vehicle constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarSpec {
    /// Mass, kg.
    pub mass: f64,
    /// Distance between axles, m.
    pub wheelbase: f64,
    /// Maximum front-wheel angle, rad.
    pub max_steer: f64,
    /// Fastest change of the wheel angle, rad/s.
    pub steer_rate: f64,
    /// Drive force at full throttle, N.
    pub drive_force: f64,
    /// Engine power limit, W.
    pub power: f64,
    /// Brake force at full brake, N.
    pub brake_force: f64,
    /// Rolling-resistance coefficient.
    pub rolling: f64,
    /// Drag force per (m/s)², N.
    pub drag: f64,
    /// Drivetrain (engine-braking) drag per m/s, N: see the module docs.
    pub damping: f64,
    /// Length and width of the body, m.
    pub size: (f64, f64),
}

impl Default for CarSpec {
    fn default() -> Self {
        Self {
            mass: 1500.0,
            wheelbase: 2.7,
            max_steer: 35f64.to_radians(),
            steer_rate: 1.4,
            drive_force: 3600.0,
            power: 60_000.0,
            brake_force: 7500.0,
            rolling: 0.012,
            drag: 0.40,
            damping: 140.0,
            size: (4.5, 1.9),
        }
    }
}

impl CarSpec {
    /// The forces that slow the car at speed `v` without brakes: rolling
    /// resistance, air drag and drivetrain drag, N.
    pub fn resistance(&self, v: f64) -> f64 {
        self.rolling * self.mass * 9.81 + self.drag * v * v + self.damping * v
    }

    /// The deceleration at full brake and no throttle at speed `v`, m/s²:
    /// what "could it have stopped" is judged by.
    pub fn max_decel(&self, v: f64) -> f64 {
        (self.brake_force + self.resistance(v)) / self.mass
    }
}

/// The ego car's driving state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Car {
    /// Forward speed, m/s (never negative).
    pub speed: f64,
    /// Current front-wheel angle, rad.
    pub wheel: f64,
}

impl Car {
    /// Advances the car by `dt` under `control`; returns (speed, yaw rate)
    /// to drive the body with.
    pub fn advance(&mut self, spec: &CarSpec, control: Control, dt: f64) -> (f64, f64) {
        let c = control.clamped();
        let target = c.steer * spec.max_steer;
        let step = spec.steer_rate * dt;
        self.wheel += (target - self.wheel).clamp(-step, step);
        let v = self.speed;
        let drive = (c.throttle * spec.drive_force).min(spec.power / v.max(1.0));
        let resist = spec.resistance(v);
        let brake = c.brake * spec.brake_force;
        // Resistances and brakes only slow the car down: they never push it backwards.
        let decel = if v > 0.0 || drive > resist + brake {
            resist + brake
        } else {
            drive
        };
        self.speed = (v + (drive - decel) / spec.mass * dt).max(0.0);
        let mean = (v + self.speed) / 2.0;
        (self.speed, mean * self.wheel.tan() / spec.wheelbase)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(car: &mut Car, c: Control, seconds: f64) -> f64 {
        let spec = CarSpec::default();
        let dt = 0.05;
        let mut dist = 0.0;
        for _ in 0..(seconds / dt).round() as usize {
            let (v, _) = car.advance(&spec, c, dt);
            dist += v * dt;
        }
        dist
    }

    #[test]
    fn accelerates_to_36_kmh_in_4_to_6_s() {
        let mut car = Car::default();
        let spec = CarSpec::default();
        let mut t = 0.0;
        while car.speed < 10.0 {
            car.advance(
                &spec,
                Control {
                    throttle: 1.0,
                    ..Control::default()
                },
                0.05,
            );
            t += 0.05;
            assert!(t < 10.0);
        }
        assert!((4.0..=6.0).contains(&t), "0-36 km/h in {t} s");
    }

    #[test]
    fn stops_from_36_kmh_in_about_10_m() {
        let mut car = Car {
            speed: 10.0,
            wheel: 0.0,
        };
        let d = run(
            &mut car,
            Control {
                brake: 1.0,
                ..Control::default()
            },
            5.0,
        );
        assert_eq!(car.speed, 0.0);
        assert!((8.0..=11.0).contains(&d), "stopping distance {d} m");
    }

    #[test]
    fn throttle_sets_a_speed_and_releasing_it_slows_the_car() {
        // Steady throttle 0.2 → about 14 km/h, as CARLA 0.8.4's car.
        let mut car = Car::default();
        let gentle = Control {
            throttle: 0.2,
            ..Control::default()
        };
        run(&mut car, gentle, 60.0);
        let kmh = car.speed * 3.6;
        assert!((12.0..=17.0).contains(&kmh), "{kmh} km/h at throttle 0.2");
        // Released at 36 km/h: about 1 m/s² of engine braking.
        let mut car = Car {
            speed: 10.0,
            wheel: 0.0,
        };
        run(&mut car, Control::default(), 1.0);
        let decel = 10.0 - car.speed;
        assert!((0.8..=1.3).contains(&decel), "{decel} m/s² coasting");
    }

    #[test]
    fn no_reverse_and_rolling_resistance() {
        let mut car = Car {
            speed: 2.0,
            wheel: 0.0,
        };
        run(&mut car, Control::default(), 30.0);
        assert_eq!(car.speed, 0.0, "coasting stops the car, never reverses it");
        run(
            &mut car,
            Control {
                brake: 1.0,
                ..Control::default()
            },
            1.0,
        );
        assert_eq!(car.speed, 0.0);
    }

    #[test]
    fn steering_is_rate_limited() {
        let mut car = Car {
            speed: 5.0,
            wheel: 0.0,
        };
        let spec = CarSpec::default();
        car.advance(
            &spec,
            Control {
                steer: 1.0,
                throttle: 0.3,
                brake: 0.0,
            },
            0.1,
        );
        assert!((car.wheel - 0.14).abs() < 1e-9);
        run(
            &mut car,
            Control {
                steer: 1.0,
                throttle: 0.3,
                brake: 0.0,
            },
            1.0,
        );
        assert!((car.wheel - spec.max_steer).abs() < 1e-9);
        let bad = Control {
            steer: f64::NAN,
            throttle: 7.0,
            brake: -1.0,
        }
        .clamped();
        assert_eq!(
            bad,
            Control {
                steer: 0.0,
                throttle: 1.0,
                brake: 0.0
            }
        );
    }
}
