//! The simulated world: a town with an ego car, NPC traffic, pedestrians and
//! traffic lights, advanced in fixed 0.1 s frames (CARLA's synchronous 10 Hz
//! benchmark rate) with two physics sub-steps each. Everything random comes
//! from the scenario seed, one stream per purpose, and nothing reads the
//! wall clock, so the same scenario and controls give the same bits.

mod ego;
mod lights;
mod measure;
mod monitor;
mod pedestrian;
mod physics;
mod rng;
mod traffic;

use std::sync::Arc;

use glam::DVec2;
use rand::seq::SliceRandom;

pub use ego::{Car, CarSpec, Control};
pub use lights::{GREEN_S, LightState, Lights, YELLOW_S};
pub use measure::{AgentState, Collisions, EgoState, Measurements};
pub use monitor::{Monitor, TrafficReport, WINDOW_S};
pub use pedestrian::{Gait, Pedestrian, Walkers};
pub use physics::Hit;
pub use rng::{Purpose, stream};
pub use traffic::{Traffic, Vehicle};

use crate::geom::{OrientedBox, dir_of};
use crate::town::Town;

/// Length of one frame, s.
pub const FRAME_DT: f64 = 0.1;
/// Physics sub-steps per frame.
pub const SUBSTEPS: usize = 2;

/// What to simulate.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The town.
    pub town: Arc<Town>,
    /// CARLA weather id (1..14); the camera uses it.
    pub weather: u8,
    /// Number of NPC vehicles.
    pub vehicles: usize,
    /// Number of pedestrians.
    pub pedestrians: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// Spawn point of the ego, or no ego.
    pub ego: Option<usize>,
}

/// Why a scenario cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// The ego's spawn point does not exist.
    #[error("{town} has {count} spawn points, there is no spawn point {index} for the ego")]
    NoSpawnPoint {
        /// Town.
        town: String,
        /// Spawn points it has.
        count: usize,
        /// Index asked for.
        index: usize,
    },
    /// More vehicles than free spawn points.
    #[error("{town} has {free} free spawn points, {asked} vehicles do not fit")]
    TooManyVehicles {
        /// Town.
        town: String,
        /// Free spawn points.
        free: usize,
        /// Vehicles asked for.
        asked: usize,
    },
    /// A weather id outside CARLA's presets 1..14.
    #[error("weather {0} is not one of CARLA's presets 1..=14")]
    Weather(u8),
}

/// Clear distance around a spawn point for another vehicle to start there, m.
const SPAWN_CLEARANCE: f64 = 8.0;

struct Ego {
    spec: CarSpec,
    car: Car,
    control: Control,
    pos: DVec2,
    yaw: f64,
    speed: f64,
}

/// The world.
pub struct World {
    scenario: Scenario,
    frame: u64,
    lights: Lights,
    traffic: Traffic,
    walkers: Walkers,
    physics: Physics,
    ego: Option<Ego>,
    collisions: Collisions,
    measurements: Measurements,
}

use physics::Physics;

impl World {
    /// Spawns the scenario: the ego at its spawn point, vehicles at other
    /// free spawn points, pedestrians on sidewalks.
    ///
    /// ```
    /// use std::sync::Arc;
    /// use sim::world::{Control, Scenario, World, FRAME_DT};
    ///
    /// let town = Arc::new(sim::Town::load(sim::assets::town_path("Town01")).unwrap());
    /// let scenario = Scenario { town, weather: 1, vehicles: 20, pedestrians: 30, seed: 1, ego: Some(10) };
    /// let mut world = World::new(scenario.clone()).unwrap();
    /// for _ in 0..50 {
    ///     world.step(Control { throttle: 0.5, ..Control::default() });
    /// }
    /// assert!((world.time() - 50.0 * FRAME_DT).abs() < 1e-9);
    /// let ego = world.measurements().ego.as_ref().unwrap();
    /// assert!(ego.speed > 1.0, "the ego drives off");
    /// // Same scenario, same seed: the same world, bit for bit.
    /// let mut again = World::new(scenario).unwrap();
    /// for _ in 0..50 {
    ///     again.step(Control { throttle: 0.5, ..Control::default() });
    /// }
    /// assert_eq!(again.measurements().ego.as_ref().unwrap().pos, ego.pos);
    /// ```
    pub fn new(scenario: Scenario) -> Result<Self, WorldError> {
        let town = scenario.town.clone();
        if !(1..=14).contains(&scenario.weather) {
            return Err(WorldError::Weather(scenario.weather));
        }
        let sps = town.spawn_points();
        let ego_pos = match scenario.ego {
            Some(i) if i >= sps.len() => {
                return Err(WorldError::NoSpawnPoint {
                    town: town.name().into(),
                    count: sps.len(),
                    index: i,
                });
            }
            Some(i) => Some(sps[i].pos),
            None => None,
        };
        let mut free: Vec<usize> = (0..sps.len())
            .filter(|&i| ego_pos.is_none_or(|p| p.distance(sps[i].pos) > SPAWN_CLEARANCE))
            .collect();
        if free.len() < scenario.vehicles {
            return Err(WorldError::TooManyVehicles {
                town: town.name().into(),
                free: free.len(),
                asked: scenario.vehicles,
            });
        }
        let mut vrng = stream(scenario.seed, Purpose::VehicleSpawn);
        free.shuffle(&mut vrng);
        free.truncate(scenario.vehicles);
        let traffic = Traffic::new(
            &town,
            &free,
            &mut vrng,
            stream(scenario.seed, Purpose::VehicleRoute),
        );
        let mut prng = stream(scenario.seed, Purpose::PedestrianSpawn);
        let walkers = Walkers::new(
            &town,
            scenario.pedestrians,
            &mut prng,
            stream(scenario.seed, Purpose::PedestrianWalk),
        );
        let mut physics = Physics::new(
            &town,
            &traffic.vehicles,
            &walkers.pedestrians,
            FRAME_DT / SUBSTEPS as f64,
        );
        let ego = scenario.ego.map(|i| {
            let spec = CarSpec::default();
            let sp = &sps[i];
            physics.add_ego(sp.pos, sp.yaw, (spec.size.0, spec.size.1, 1.5), spec.mass);
            Ego {
                spec,
                car: Car::default(),
                control: Control::default(),
                pos: sp.pos,
                yaw: sp.yaw,
                speed: 0.0,
            }
        });
        let lights = Lights::new(&town, scenario.seed);
        let mut w = Self {
            scenario,
            frame: 0,
            lights,
            traffic,
            walkers,
            physics,
            ego,
            collisions: Collisions::default(),
            measurements: Measurements::default(),
        };
        w.measure(Vec::new());
        Ok(w)
    }

    /// Advances one frame (0.1 s) with the ego driven by `control`.
    pub fn step(&mut self, control: Control) -> &Measurements {
        let town = self.scenario.town.clone();
        let ego_on_lane = self.ego.as_ref().and_then(|e| {
            town.locate(e.pos, dir_of(e.yaw))
                .map(|(l, s)| (l, s, e.spec.size.0))
        });
        let crossing = self.walkers.crossing();
        self.traffic.plan_frame(
            &town,
            &self.lights,
            &traffic::Obstacles {
                ego: ego_on_lane,
                crossing: &crossing,
            },
        );
        let dt = FRAME_DT / SUBSTEPS as f64;
        let mut hits = Vec::new();
        for k in 0..SUBSTEPS {
            let t = self.time() + dt * (k + 1) as f64;
            self.traffic.advance(&town, dt, t);
            let mut cars: Vec<(DVec2, DVec2, f64)> = self
                .traffic
                .vehicles
                .iter()
                .map(|v| (v.pos, dir_of(v.yaw), v.speed))
                .collect();
            if let Some(e) = &self.ego {
                cars.push((e.pos, dir_of(e.yaw), e.car.speed));
            }
            self.walkers.advance(dt, &cars);
            self.physics
                .set_agents(&self.traffic.vehicles, &self.walkers.pedestrians);
            let (speed, yaw_rate) = match &mut self.ego {
                Some(e) => {
                    e.control = control.clamped();
                    e.car.advance(&e.spec, e.control, dt)
                }
                None => (0.0, 0.0),
            };
            hits.extend(self.physics.step(speed, yaw_rate));
            if let (Some(e), Some((pos, yaw, vel))) = (&mut self.ego, self.physics.ego_state()) {
                e.pos = pos;
                e.yaw = yaw;
                // Contacts may have slowed or pushed the car: its speed is what it moves at.
                e.car.speed = vel.dot(dir_of(yaw)).max(0.0);
                e.speed = vel.length();
            }
        }
        self.frame += 1;
        self.lights.update(self.time());
        let time = self.time();
        let ego_pos = self.ego.as_ref().map(|e| e.pos);
        self.traffic
            .unstick(&town, &self.lights, time, |sp, vehicles| {
                let p = town.spawn_points()[sp].pos;
                vehicles.iter().all(|v| v.pos.distance(p) > SPAWN_CLEARANCE)
                    && ego_pos.is_none_or(|e| e.distance(p) > SPAWN_CLEARANCE)
            });
        for (hit, _) in &hits {
            if let Hit::Pedestrian(i) = hit {
                self.walkers.hit(*i);
            }
        }
        self.measure(hits);
        &self.measurements
    }

    fn measure(&mut self, hits: Vec<(Hit, f64)>) {
        let town = &self.scenario.town;
        let mut frame_hits: Vec<(Hit, f64)> = Vec::new();
        for (hit, impulse) in hits {
            if impulse <= 0.0 {
                continue;
            }
            match hit {
                Hit::Vehicle(_) => self.collisions.vehicles += impulse,
                Hit::Pedestrian(_) => self.collisions.pedestrians += impulse,
                Hit::Other => self.collisions.other += impulse,
            }
            match frame_hits.iter_mut().find(|(h, _)| *h == hit) {
                Some(entry) => entry.1 += impulse,
                None => frame_hits.push((hit, impulse)),
            }
        }
        let prev_speed = self.measurements.ego.map(|e| e.speed);
        let ego = self.ego.as_ref().map(|e| {
            let fp = OrientedBox {
                centre: e.pos,
                yaw: e.yaw,
                half_extents: DVec2::new(e.spec.size.0 / 2.0, e.spec.size.1 / 2.0),
            };
            let fr = town.footprint_fractions(&fp);
            let forward = e.car.speed;
            EgoState {
                pos: e.pos,
                yaw: e.yaw,
                speed: forward,
                accel: prev_speed.map_or(0.0, |p| (forward - p) / FRAME_DT),
                control: e.control,
                offroad: fr.offroad,
                otherlane: fr.otherlane,
                junction: match town.surface_at(e.pos) {
                    crate::town::Surface::Junction(j) => Some(j),
                    _ => None,
                },
            }
        });
        self.measurements = Measurements {
            frame: self.frame,
            time: self.time(),
            ego,
            collisions: self.collisions,
            hits: frame_hits,
            lights: self.lights.states().to_vec(),
            vehicles: self
                .traffic
                .vehicles
                .iter()
                .map(|v| AgentState {
                    pos: v.pos,
                    yaw: v.yaw,
                    speed: v.speed,
                    size: (v.size.0, v.size.1),
                })
                .collect(),
            pedestrians: self
                .walkers
                .pedestrians
                .iter()
                .map(|p| AgentState {
                    pos: p.pos,
                    yaw: p.yaw,
                    speed: if matches!(p.gait, Gait::Hit { .. }) {
                        0.0
                    } else {
                        p.speed
                    },
                    size: (0.6, 0.6),
                })
                .collect(),
        };
    }

    /// Scripted scenes: puts the ego at `pos` facing `yaw` at `speed`.
    pub fn teleport_ego(&mut self, pos: DVec2, yaw: f64, speed: f64) {
        if let Some(e) = &mut self.ego {
            e.pos = pos;
            e.yaw = yaw;
            e.car.speed = speed.max(0.0);
            e.speed = e.car.speed;
            self.physics.teleport_ego(pos, yaw, e.car.speed);
        }
        self.measure(Vec::new());
    }

    /// Scripted scenes: parks a sedan at distance `s` on `lane`; returns its index.
    pub fn add_parked_vehicle(&mut self, lane: crate::town::LaneId, s: f64) -> usize {
        let town = self.scenario.town.clone();
        let i = self.traffic.add_parked(&town, lane, s, (4.6, 1.8, 1.45));
        self.physics.add_vehicle(&self.traffic.vehicles[i]);
        self.measure(Vec::new());
        i
    }

    /// Scripted scenes: a pedestrian starts crossing `road` at distance `s`
    /// along its centre line from side `side`; returns its index.
    pub fn add_crossing_pedestrian(
        &mut self,
        road: crate::town::RoadId,
        s: f64,
        side: f64,
    ) -> usize {
        let i = self.walkers.add_crossing(road, s, side, 1.3);
        self.physics.add_pedestrian(&self.walkers.pedestrians[i]);
        self.measure(Vec::new());
        i
    }

    /// Scripted scenes: holds traffic light `id` at `state` (`None`: back to its cycle).
    pub fn hold_light(&mut self, id: usize, state: Option<LightState>) {
        self.lights.hold(id, state);
        self.measure(Vec::new());
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.frame as f64 * FRAME_DT
    }
    /// The last frame's measurements.
    pub fn measurements(&self) -> &Measurements {
        &self.measurements
    }
    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    /// The town.
    pub fn town(&self) -> &Town {
        &self.scenario.town
    }
    /// Traffic lights.
    pub fn lights(&self) -> &Lights {
        &self.lights
    }
    /// NPC vehicles.
    pub fn traffic(&self) -> &Traffic {
        &self.traffic
    }
    /// Pedestrians.
    pub fn walkers(&self) -> &Walkers {
        &self.walkers
    }
}
