//! How good a driver the expert is: random routes in traffic, each driven
//! to its goal or to NoCrash's timeout, with every infraction counted.

use std::sync::Arc;

use rand::RngExt;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::Expert;
use crate::Town;
use crate::driver::Driver;
use crate::episode::{Episode, EpisodeError, Infractions};
use crate::route::{nocrash_timeout_s, plan_spawns};
use crate::world::{Purpose, Scenario, stream};

/// Shortest random route, m.
pub const MIN_ROUTE_M: f64 = 100.0;

/// The outcome of one route.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RouteOutcome {
    /// Route number in the evaluation.
    pub index: usize,
    /// Start and goal spawn points.
    pub start: usize,
    /// Goal spawn point.
    pub goal: usize,
    /// Route length, m.
    pub length: f64,
    /// Reached the goal before the timeout.
    pub reached: bool,
    /// Simulated seconds driven.
    pub seconds: f64,
    /// What went wrong, if anything.
    pub infractions: Infractions,
}

impl RouteOutcome {
    /// Reached the goal with no infraction.
    pub fn success(&self) -> bool {
        self.reached && self.infractions.clean()
    }

    /// The first failure mode, for reports.
    pub fn failure(&self) -> Option<&'static str> {
        let i = &self.infractions;
        Some(if i.vehicle_collisions > 0 {
            "collision with a vehicle"
        } else if i.pedestrian_collisions > 0 {
            "collision with a pedestrian"
        } else if i.other_collisions > 0 {
            "collision with the scenery"
        } else if i.red_lights > 0 {
            "red light"
        } else if i.otherlane > 0 {
            "opposite lane"
        } else if i.offroad > 0 {
            "off road"
        } else if !self.reached {
            "timeout"
        } else {
            return None;
        })
    }
}

/// A random pair of spawn points at least [`MIN_ROUTE_M`] apart by road.
pub fn random_route(town: &Town, rng: &mut impl rand::Rng) -> (usize, usize) {
    let n = town.spawn_points().len();
    loop {
        let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
        if a != b && plan_spawns(town, a, b).is_ok_and(|r| r.length() >= MIN_ROUTE_M) {
            return (a, b);
        }
    }
}

/// Drives the random routes numbered `routes` in `town` with the given
/// traffic, in parallel on rayon's pool; route `k` uses scenario seed
/// `seed + k`, so a route's outcome does not depend on which others are
/// driven (a shard's routes are the unsharded run's).
pub fn evaluate(
    town: &Arc<Town>,
    vehicles: usize,
    pedestrians: usize,
    routes: &[usize],
    seed: u64,
    on_done: &(dyn Fn(&RouteOutcome) + Sync),
) -> Result<Vec<RouteOutcome>, EpisodeError> {
    routes
        .par_iter()
        .map(|&k| {
            let s = seed.wrapping_add(k as u64);
            let (start, goal) = random_route(town, &mut stream(s, Purpose::Episode));
            let scenario = Scenario {
                town: town.clone(),
                weather: 1,
                vehicles,
                pedestrians,
                seed: s,
                ego: Some(start),
            };
            let mut ep = Episode::new(scenario, goal)?;
            let length = ep.route().length();
            let timeout = nocrash_timeout_s(length);
            let mut expert = Expert::default();
            expert.reset(ep.info());
            while !ep.at_goal() && ep.world().time() < timeout {
                let control = {
                    let obs = ep.observe(None);
                    expert.act(&obs, ep.command())
                };
                ep.step(control);
                if ep.infractions().collided() {
                    break;
                }
            }
            let out = RouteOutcome {
                index: k,
                start,
                goal,
                length,
                reached: ep.at_goal(),
                seconds: ep.world().time(),
                infractions: *ep.infractions(),
            };
            on_done(&out);
            Ok(out)
        })
        .collect()
}
