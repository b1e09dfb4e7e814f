//! The smallest tour of the simulator: load a town, build an episode with
//! traffic, drive the rule-based expert along its route frame by frame,
//! and print how it went.
//!
//! `cargo run --release -p sim --example expert_drive -- [START GOAL]`
//! (spawn points of Town01; default 105 → 29, a route with two turns).

use std::sync::Arc;

use sim::Town;
use sim::driver::Driver;
use sim::episode::Episode;
use sim::expert::Expert;
use sim::route::nocrash_timeout_s;
use sim::world::Scenario;

fn main() -> anyhow::Result<()> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let (start, goal) = match args[..] {
        [a, b] => (a, b),
        _ => (105, 29),
    };
    let town = Arc::new(Town::load(sim::assets::town_path("Town01"))?);
    let scenario = Scenario {
        town,
        weather: 1,
        vehicles: 20,
        pedestrians: 50,
        seed: 7,
        ego: Some(start),
    };
    // The episode plans the route from the ego's spawn point to the goal.
    let mut ep = Episode::new(scenario, goal)?;
    let timeout = nocrash_timeout_s(ep.route().length());
    let mut expert = Expert::default();
    expert.reset(ep.info());
    // world → observation → driver → control → world, every 0.1 s.
    while !ep.at_goal() && ep.world().time() < timeout && !ep.infractions().collided() {
        let control = expert.act(&ep.observe(None), ep.command());
        ep.step(control);
    }
    let verdict = if ep.at_goal() {
        "reached the goal"
    } else if ep.infractions().collided() {
        "collided"
    } else {
        "timed out"
    };
    println!(
        "Town01 {start} → {goal}: {:.0} m route, {verdict} after {:.1} s; infractions: {:?}",
        ep.route().length(),
        ep.world().time(),
        ep.infractions()
    );
    Ok(())
}
