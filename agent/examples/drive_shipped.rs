//! A shipped network driving one episode from the camera: load it from
//! `models/`, render the 200×88 camera every frame, let the network
//! choose the controls, and print how it went.
//!
//! `cargo run --release -p agent --example drive_shipped -- [squeeze|sam|sam-nm|cilrs|res-nm] [START GOAL]`
//! (Town01 spawn points, no traffic, weather 1; default squeeze, 105 → 29).

use std::sync::Arc;

use agent::policy::Policy;
use agent::train::Pick;
use sim::Town;
use sim::driver::Driver;
use sim::episode::Episode;
use sim::render::Renderer;
use sim::route::nocrash_timeout_s;
use sim::weather::Weather;
use sim::world::Scenario;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("squeeze", String::as_str);
    let (start, goal) = match args.get(1..3) {
        Some([a, b]) => (a.parse()?, b.parse()?),
        _ => (105, 29),
    };
    let dir = agent::ship::shipped_dir(&format!("{name}-cpu"));
    let mut policy = Policy::load_for_driving(&dir, Pick::Stale, 2)?;
    let town = Arc::new(Town::load(sim::assets::town_path("Town01"))?);
    let weather = Weather::load_id(&sim::assets::data_root().join("weathers"), 1)?;
    let mut renderer = Renderer::new()?;
    let scene = renderer.prepare(&town)?;
    let scenario = Scenario {
        town,
        weather: 1,
        vehicles: 0,
        pedestrians: 0,
        seed: 0,
        ego: Some(start),
    };
    let mut ep = Episode::new(scenario, goal)?;
    let timeout = nocrash_timeout_s(ep.route().length());
    Driver::reset(&mut policy, ep.info());
    while !ep.at_goal() && ep.world().time() < timeout && !ep.infractions().collided() {
        let camera = renderer.render(&scene, ep.world(), &weather)?;
        let control = Driver::act(&mut policy, &ep.observe(Some(&camera)), ep.command());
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
        "{name} on Town01 {start} → {goal}: {:.0} m route, {verdict} after {:.1} s; infractions: {:?}",
        ep.route().length(),
        ep.world().time(),
        ep.infractions()
    );
    Ok(())
}
