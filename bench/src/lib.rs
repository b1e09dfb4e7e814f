//! # bench — the paper's benchmarks in closed loop, with trained drivers
//!
//! The runs themselves — plans, episodes, lockstep batches, results files,
//! shards, tables, videos — are the `harness` crate's (no neural network
//! in it), re-exported here under their old paths. What `bench` adds is
//! the drivers that need libtorch: [`driver_spec`] turns a `--driver`
//! value into the expert, a shipped network or one's own run.

pub mod driver_spec;
pub use harness::{
    comparison, episode, folder, identity, judge, lead_map, lockstep, machine, pairs, progress,
    published, record, report, runner, shard, suite, table, tape, video,
};
