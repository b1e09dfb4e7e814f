//! What several command groups share: the traffic flags of the commands
//! that step a world (`run`, `bench-step`, `expert`, `bench-render`),
//! loading a town by name, and printing a command's output. Helpers that
//! only one group uses live in that group's file instead.

use std::sync::Arc;

use anyhow::Result;
use sim::assets;
use sim::town::Town;
use sim::world::{Scenario, World};

/// A town and how much traffic to put in it.
#[derive(clap::Args)]
pub struct TrafficArgs {
    /// Town name (towns/NAME.ron) or path.
    #[arg(long, default_value = "Town01")]
    pub town: String,
    /// NPC vehicles.
    #[arg(long, default_value_t = 100)]
    pub vehicles: usize,
    /// Pedestrians.
    #[arg(long, default_value_t = 250)]
    pub pedestrians: usize,
}

impl TrafficArgs {
    /// The town and a world with this traffic, the given seed and ego.
    pub fn world(&self, seed: u64, ego: Option<usize>) -> Result<(Arc<Town>, World)> {
        let town = Arc::new(load_town(&self.town)?);
        let scenario = Scenario {
            town: town.clone(),
            weather: 1,
            vehicles: self.vehicles,
            pedestrians: self.pedestrians,
            seed,
            ego,
        };
        Ok((town, World::new(scenario)?))
    }
}

/// Loads a town by name (towns/NAME.ron) or path.
pub fn load_town(name: &str) -> Result<Town> {
    let path = assets::town_path(name);
    Ok(Town::load(&path)?)
}

/// Prints the command's output; a closed pipe (`sim routes | head`) is not an error.
pub fn emit(text: &str) -> Result<()> {
    use std::io::Write as _;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}
