//! An episode stepped under its judge: the world and route built from a
//! scenario, every frame judged as it is stepped. It is what both the
//! benchmarks' runners step (`harness`'s `Running`, an episode of a suite
//! with the suite's rules) and the Python simulator (a start, goal and
//! rules of the user's), so both judge a frame in exactly one way.

use crate::episode::{Episode, EpisodeError};
use crate::judge::{End, Judge, Rules};
use crate::world::{Control, Scenario};

/// An episode and its judge.
pub struct Judged {
    /// The episode.
    pub ep: Episode,
    judge: Judge,
    rules: Rules,
    route_m: f64,
}

impl Judged {
    /// Builds the scenario's world and the route from its ego's spawn
    /// point to spawn point `goal`, judged by the rules `rules_for` gives
    /// for the route's length.
    pub fn start(
        scenario: Scenario,
        goal: usize,
        rules_for: impl FnOnce(f64) -> Rules,
    ) -> Result<Self, EpisodeError> {
        let ep = Episode::new(scenario, goal)?;
        // Planning the route checked that the goal is a spawn point.
        let goal_pos = ep.world().scenario().town.spawn_points()[goal].pos;
        let route_m = ep.route().length();
        let rules = rules_for(route_m);
        Ok(Self {
            ep,
            judge: Judge::new(rules, goal_pos),
            rules,
            route_m,
        })
    }

    /// Steps one frame with `control` and judges it: the episode's end,
    /// once there is one.
    pub fn step(&mut self, control: Control) -> Option<End> {
        self.ep.step(control);
        self.judge_frame()
    }

    /// Judges the frame just stepped: the episode's end, once there is one.
    pub fn judge_frame(&mut self) -> Option<End> {
        let world = self.ep.world();
        self.judge
            .frame(&world.scenario().town, world.measurements())
    }

    /// The judge: its counts and distances so far.
    pub fn judge(&self) -> &Judge {
        &self.judge
    }

    /// The rules the episode is judged by.
    pub fn rules(&self) -> Rules {
        self.rules
    }

    /// The route's length, m.
    pub fn route_m(&self) -> f64 {
        self.route_m
    }
}
