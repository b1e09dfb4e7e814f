//! One driving episode: the world, the route the ego follows, its progress
//! along it, and the infractions it commits. The collector and the
//! benchmark run every driver through this, so commands, intentions and
//! infractions mean the same everywhere.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::driver::{self, EpisodeInfo, Intentions, Observation, Waypoints};
use crate::geom::dir_of;
use crate::render::CameraImage;
use crate::route::{self, Command, Route, RouteError};
use crate::world::{CarSpec, Control, Hit, LightState, Measurements, Scenario, World, WorldError};

/// How far back and ahead of the last progress the car is looked for on its
/// route, m: a route that comes back along the other lane is not confused
/// with the stretch the car is on.
const TRACK_BACK: f64 = 3.0;
const TRACK_AHEAD: f64 = 12.0;
/// The goal counts as reached within this distance along the route, m.
pub const GOAL_REACHED_M: f64 = 2.0;
/// CARLA's off-road infraction: the footprint share off road rises above this.
pub const OFFROAD_THRESHOLD: f64 = 0.3;
/// CARLA's opposite-lane infraction threshold.
pub const OTHERLANE_THRESHOLD: f64 = 0.4;

/// Why an episode cannot start.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// The world could not be built.
    #[error(transparent)]
    World(#[from] WorldError),
    /// No route from start to goal.
    #[error(transparent)]
    Route(#[from] RouteError),
    /// The scenario has no ego.
    #[error("an episode needs an ego spawn point")]
    NoEgo,
    /// The ego is not on a lane to plan from.
    #[error("the ego at ({0:.1}, {1:.1}) is on no lane to plan a route from")]
    OffLane(f64, f64),
}

/// Infractions so far, counted as CARLA's benchmarks do.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Infractions {
    /// Frames in which the ego touched a vehicle.
    pub vehicle_collisions: u32,
    /// Frames in which the ego touched a pedestrian.
    pub pedestrian_collisions: u32,
    /// Frames in which the ego touched anything else.
    pub other_collisions: u32,
    /// Stop lines crossed on red.
    pub red_lights: u32,
    /// Stop lines crossed on green or yellow.
    pub green_lights: u32,
    /// Times the footprint went more than 40 % onto the opposite lane.
    pub otherlane: u32,
    /// Times the footprint went more than 30 % off road.
    pub offroad: u32,
}

impl Infractions {
    /// Any collision at all.
    pub fn collided(&self) -> bool {
        self.vehicle_collisions + self.pedestrian_collisions + self.other_collisions > 0
    }

    /// Nothing but clean driving: no collision, red light, opposite lane or off road.
    pub fn clean(&self) -> bool {
        !self.collided() && self.red_lights == 0 && self.otherlane == 0 && self.offroad == 0
    }
}

/// A running episode.
///
/// The expert driving Town01's spawn point 105 to 29 with traffic:
///
/// ```
/// use std::sync::Arc;
/// use sim::driver::Driver;
/// use sim::{episode::Episode, expert::Expert, world::Scenario, Town};
///
/// let town = Arc::new(Town::load(sim::assets::town_path("Town01")).unwrap());
/// let scenario = Scenario { town, weather: 1, vehicles: 10, pedestrians: 20, seed: 7, ego: Some(105) };
/// let mut ep = Episode::new(scenario, 29).unwrap();
/// let mut expert = Expert::default();
/// expert.reset(ep.info());
/// while !ep.at_goal() && ep.world().time() < 300.0 {
///     let control = expert.act(&ep.observe(None), ep.command());
///     ep.step(control);
/// }
/// assert!(ep.at_goal() && !ep.infractions().collided());
/// ```
pub struct Episode {
    world: World,
    route: Route,
    progress: f64,
    info: EpisodeInfo,
    infractions: Infractions,
    armed: (bool, bool),
    light_setback: f64,
}

impl Episode {
    /// Builds the world of `scenario` (which must have an ego) and plans the
    /// route from its spawn point to spawn point `goal`.
    pub fn new(scenario: Scenario, goal: usize) -> Result<Self, EpisodeError> {
        let start = scenario.ego.ok_or(EpisodeError::NoEgo)?;
        let route = route::plan_spawns(&scenario.town, start, goal)?;
        let info = EpisodeInfo {
            town: scenario.town.name().to_string(),
            weather: scenario.weather,
            start,
            goal,
            vehicles: scenario.vehicles,
            pedestrians: scenario.pedestrians,
            seed: scenario.seed,
        };
        let world = World::new(scenario)?;
        Ok(Self {
            world,
            route,
            progress: 0.0,
            info,
            infractions: Infractions::default(),
            armed: (true, true),
            light_setback: 0.0,
        })
    }

    /// Moves the light rule's stop point `m` metres further back from the
    /// stop line (a collection setting, `light_setback_m`; 0 by default).
    pub fn with_light_setback(mut self, m: f64) -> Self {
        self.light_setback = m;
        self
    }

    /// Plans a new route from where the ego is to spawn point `goal`, for
    /// drives that go on after reaching a goal.
    pub fn replan(&mut self, goal: usize) -> Result<(), EpisodeError> {
        let town: Arc<crate::Town> = self.world.scenario().town.clone();
        let ego = self.world.measurements().ego.ok_or(EpisodeError::NoEgo)?;
        let from = town
            .locate(ego.pos, dir_of(ego.yaw))
            .ok_or(EpisodeError::OffLane(ego.pos.x, ego.pos.y))?;
        let Some(sp) = town.spawn_points().get(goal) else {
            return Err(RouteError::NoSpawnPoint {
                town: town.name().into(),
                count: town.spawn_points().len(),
                index: goal,
            }
            .into());
        };
        self.route = route::plan(&town, from, (sp.lane, sp.s))?;
        self.progress = 0.0;
        self.info.goal = goal;
        Ok(())
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The route being followed.
    pub fn route(&self) -> &Route {
        &self.route
    }
    /// What the driver was told at the start.
    pub fn info(&self) -> &EpisodeInfo {
        &self.info
    }
    /// Distance driven along the route, m.
    pub fn progress(&self) -> f64 {
        self.progress
    }
    /// Route distance left to the goal, m.
    pub fn remaining(&self) -> f64 {
        (self.route.length() - self.progress).max(0.0)
    }
    /// Infractions so far.
    pub fn infractions(&self) -> &Infractions {
        &self.infractions
    }
    /// Whether the ego has reached the goal.
    pub fn at_goal(&self) -> bool {
        self.remaining() < GOAL_REACHED_M
    }
    /// The route's command for this frame (CARLA's planner).
    pub fn command(&self) -> Command {
        self.route.command_at(self.progress)
    }
    /// The route's waypoints ahead of the ego.
    pub fn waypoints(&self) -> Waypoints {
        driver::waypoints(&self.world, &self.route, self.progress)
    }
    /// The stop intentions of this frame.
    pub fn intentions(&self, wp: &Waypoints) -> Intentions {
        driver::intentions(
            &self.world,
            &self.route,
            self.progress,
            wp,
            self.light_setback,
        )
    }

    /// What a driver sees now.
    pub fn observe<'a>(&'a self, camera: Option<&'a CameraImage>) -> Observation<'a> {
        let waypoints = self.waypoints();
        Observation {
            speed: self.world.measurements().ego.map_or(0.0, |e| e.speed),
            camera,
            intentions: self.intentions(&waypoints),
            waypoints,
            world: &self.world,
        }
    }

    /// Advances one frame with `control`; updates progress and infractions.
    pub fn step(&mut self, control: Control) -> &Measurements {
        let before = self.progress;
        self.world.step(control);
        let m = self.world.measurements();
        let Some(ego) = m.ego else {
            return m;
        };
        self.progress = self
            .route
            .line
            .project_within(ego.pos, before - TRACK_BACK, before + TRACK_AHEAD)
            .s;
        let inf = &mut self.infractions;
        for (hit, _) in &m.hits {
            match hit {
                Hit::Vehicle(_) => inf.vehicle_collisions += 1,
                Hit::Pedestrian(_) => inf.pedestrian_collisions += 1,
                Hit::Other => inf.other_collisions += 1,
            }
        }
        let half = CarSpec::default().size.0 / 2.0;
        for (c, approach) in self.route.crossings.iter().zip(&self.route.approaches) {
            // The front bumper crossed this stop line during the frame.
            if before + half < c.0 && self.progress + half >= c.0 {
                match approach.and_then(|l| self.world.lights().approach_state(l)) {
                    Some(LightState::Red) => inf.red_lights += 1,
                    Some(_) => inf.green_lights += 1,
                    None => {}
                }
            }
        }
        excursion(
            &mut self.armed.0,
            ego.otherlane,
            OTHERLANE_THRESHOLD,
            &mut inf.otherlane,
        );
        excursion(
            &mut self.armed.1,
            ego.offroad,
            OFFROAD_THRESHOLD,
            &mut inf.offroad,
        );
        m
    }
}

/// Counts one excursion each time `share` rises above `threshold`; the
/// counter is re-armed once the share is back under half the threshold.
fn excursion(armed: &mut bool, share: f64, threshold: f64, count: &mut u32) {
    if *armed && share > threshold {
        *count += 1;
        *armed = false;
    } else if share < threshold / 2.0 {
        *armed = true;
    }
}
