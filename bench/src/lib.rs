//! # bench — the paper's benchmarks in closed loop
//!
//! Drives any [`sim::driver::Driver`] (the expert, or a trained squeeze or
//! mimic network) through NoCrash, Traffic-light, Traffic-school and
//! CoRL2017 in our world, judges every episode by CARLA 0.8.4's rules, and
//! prints the paper's tables.
//!
//! - [`suite`]: suites as RON data (`suites/*.ron`).
//! - [`judge`]: the per-frame rules (arrival, timeout, collisions, lights,
//!   lane and off-road infractions).
//! - [`episode`]: one episode under way with its judge, shared by the
//!   runners and the video replay; the towns and weathers they load.
//! - [`runner`]: episodes in parallel, one world per worker.
//! - [`lockstep`]: episodes side by side in batch slots, one batched
//!   driver call per frame (how networks are benchmarked).
//! - [`record`]: `episodes.jsonl`, appended per episode, resumable.
//! - [`shard`]: shard I of N of a run, for clusters; the tables read
//!   every shard's file.
//! - [`table`]: success tables `mean ± std` over repetitions, km per
//!   infraction.
//! - [`driver_spec`]: `--driver` values, and the driver each one makes.
//! - [`published`]: the paper's numbers.
//! - [`tape`]: what a video keeps of an episode as it runs.
//! - [`video`]: bird's-eye and camera GIFs of chosen episodes.

pub mod driver_spec;
pub mod episode;
/// The judge lives in `sim` (one verdict for every runner); re-exported
/// here, where the benchmarks' code names it.
pub use sim::judge;
pub mod lockstep;
pub mod published;
pub mod record;
pub mod runner;
pub mod shard;
pub mod suite;
pub mod table;
pub mod tape;
pub mod video;
