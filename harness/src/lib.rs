//! # harness — closed-loop benchmark runs for any driver
//!
//! Runs a suite's episodes (NoCrash, Traffic-light, Traffic-school,
//! CoRL2017) with any [`sim::driver::Driver`] or
//! [`sim::driver::BatchDriver`], judges every episode by CARLA 0.8.4's
//! rules, files the records and makes the paper's tables. It knows no
//! neural network: the `bench` binary adds the trained drivers (`agent`,
//! libtorch) on top, and the Python package (`samdrive.bench`) drives
//! Python policies through the same runner, results files and tables.
//!
//! - [`suite`]: suites as RON data (`suites/*.ron`, sim's schema).
//! - [`judge`]: the per-frame rules (arrival, timeout, collisions, lights,
//!   lane and off-road infractions), sim's.
//! - [`episode`]: one episode under way with its judge, shared by the
//!   runners and the video replay; the towns and weathers they load.
//! - [`runner`]: the plan of a run; episodes in parallel, one world per
//!   worker.
//! - [`lockstep`]: episodes side by side in batch slots, one batched
//!   driver call per frame (how networks are benchmarked).
//! - [`progress`]: a run's meter, in simulated seconds driven out of
//!   those expected (it moves every round, not only when episodes end).
//! - [`survival`]: how much of its budget an episode is expected to drive
//!   (Kaplan–Meier over the run's episodes so far), for that meter.
//! - [`twins`]: the same, read from the same episode's other repetitions
//!   where one is known.
//! - [`record`]: `episodes.jsonl`, appended per episode, resumable.
//! - [`folder`]: a results folder opened to drive into (records so far,
//!   identity checked, machine listed), for `bench` and the Python
//!   package alike.
//! - [`identity`]: which driver wrote a results folder, so that a resumed
//!   run never mixes two drivers' episodes under one name.
//! - [`machine`]: the machines (CPU, instruction sets) that drove a
//!   folder's episodes, since a network's arithmetic differs between CPUs.
//! - [`pairs`]: two drivers, or two repetitions of one, compared
//!   episode by episode (McNemar's exact test).
//! - [`comparison`]: two results folders read and paired under a suite's
//!   scores (`bench compare`, `samdrive.bench.compare`).
//! - [`lead_map`]: each town's map with every route in the colour of the
//!   side ahead on it (`bench compare --maps`).
//! - [`shard`]: shard I of N of a run, for clusters; the tables read
//!   every shard's file.
//! - [`table`]: success tables `mean ± std` over repetitions, km per
//!   infraction, and the markdown a run files beside its records.
//! - [`report`]: the markdown, CSV and JSON a run files beside its
//!   records, and the report over a whole results directory.
//! - [`published`]: the paper's numbers.
//! - [`tape`]: what a video keeps of an episode as it runs.
//! - [`video`]: bird's-eye and camera GIFs of chosen episodes.

pub mod comparison;
pub mod episode;
pub mod folder;
pub mod identity;
/// The judge lives in `sim` (one verdict for every runner); re-exported
/// here, where the benchmarks' code names it.
pub use sim::judge;
pub mod lead_map;
pub mod lockstep;
pub mod machine;
pub mod pairs;
pub mod progress;
pub mod published;
pub mod record;
pub mod report;
pub mod runner;
pub mod shard;
pub mod suite;
pub mod survival;
pub mod table;
pub mod tape;
pub mod twins;
pub mod video;
