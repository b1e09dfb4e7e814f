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
//! - [`runner`]: episodes in parallel, one world per worker.
//! - [`lockstep`]: episodes side by side in batch slots, one batched
//!   driver call per frame (how networks are benchmarked).
//! - [`record`]: `episodes.jsonl`, appended per episode, resumable.
//! - [`table`]: success tables `mean ± std` over repetitions, km per
//!   infraction.
//! - [`driver`]: `--driver` values.
//! - [`published`]: the paper's numbers.
//! - [`video`]: bird's-eye and camera GIFs of chosen episodes.

pub mod driver;
pub mod judge;
pub mod lockstep;
pub mod published;
pub mod record;
pub mod runner;
pub mod suite;
pub mod table;
pub mod video;
