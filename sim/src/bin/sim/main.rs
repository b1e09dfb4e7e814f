//! `sim`: the simulator's command line.
//!
//! This file only parses the command line and hands each command to its
//! group's module, one file per group of commands about the same thing:
//! [`town`] (a town on its own: `info`, `map`, `routes`, `town`), [`world`]
//! (stepping a world with traffic: `run`, `bench-step`, `expert`), [`camera`]
//! (the ego camera and weathers: `render`, `bench-render`, `weathers`) and
//! [`data`] (the training data: `collect`, `dataset`). What several groups
//! share is in [`common`].

use std::io::IsTerminal;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod camera;
mod common;
mod data;
mod town;
mod world;

#[derive(Parser)]
#[command(name = "sim", about = "samdrive's town driving simulator", version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print a town's statistics.
    Info(town::InfoArgs),
    /// Draw a bird's-eye map of a town, optionally with a route.
    Map(town::MapArgs),
    /// List the routes of a benchmark suite's pose pairs in a town.
    Routes(town::RoutesArgs),
    /// Run the world (idle ego or none) and report traffic health; optionally a GIF.
    Run(world::RunArgs),
    /// Frames per second of physics + traffic, without rendering.
    BenchStep(world::BenchStepArgs),
    /// Render the ego camera (RGB beside the colourised segmentation).
    Render(camera::RenderArgs),
    /// Frames per second of camera rendering (RGB + segmentation + read-back).
    BenchRender(camera::BenchRenderArgs),
    /// List the weather presets (weathers/*.ron) with their parameters.
    Weathers,
    /// Collect the training set: the expert drives with noise, every frame is recorded.
    Collect(data::CollectArgs),
    /// Check, summarise or export a collected dataset.
    Dataset(data::DatasetArgs),
    /// Drive the rule-based expert on random routes and report how clean it drives.
    Expert(world::ExpertArgs),
    /// Town files: import from CARLA.
    Town(town::TownArgs),
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    match Cli::parse().command {
        Cmd::Info(args) => town::run_info(args),
        Cmd::Map(args) => town::run_map(args),
        Cmd::Routes(args) => town::run_routes(args),
        Cmd::Run(args) => world::run_world(args),
        Cmd::BenchStep(args) => world::run_bench_step(args),
        Cmd::Render(args) => camera::run_render(args),
        Cmd::BenchRender(args) => camera::run_bench_render(args),
        Cmd::Weathers => camera::run_weathers(),
        Cmd::Collect(args) => data::run_collect(args),
        Cmd::Dataset(args) => data::run_dataset(args),
        Cmd::Expert(args) => world::run_expert(args),
        Cmd::Town(args) => town::run_town(args),
    }
}
