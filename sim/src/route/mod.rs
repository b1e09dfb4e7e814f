//! Route planning over the lane graph, and the high-level commands a
//! conditional driving policy follows along a route (CARLA 0.8.4's numbering).

mod command;
mod plan;

pub use command::{Command, REACH_GOAL_M, TURN_LOOKAHEAD_M};
pub use plan::{Route, RouteError, plan, plan_spawns};

/// NoCrash's episode timeout (`calculate_time_out`): the time to drive the
/// route at 5 km/h, plus 20 s. CARLA measured the route on its 8.2 m node
/// grid; we use the lane route's true length.
pub fn nocrash_timeout_s(route_m: f64) -> f64 {
    route_m / 1000.0 / 5.0 * 3600.0 + 20.0
}

/// CoRL2017's timeout (the 0.8.4 base suite): 10 km/h plus 10 s.
pub fn corl2017_timeout_s(route_m: f64) -> f64 {
    route_m / 1000.0 / 10.0 * 3600.0 + 10.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timeouts_follow_the_protocol() {
        assert!((nocrash_timeout_s(1000.0) - 740.0).abs() < 1e-9);
        assert!((nocrash_timeout_s(0.0) - 20.0).abs() < 1e-9);
        assert!((corl2017_timeout_s(1000.0) - 370.0).abs() < 1e-9);
    }
}
