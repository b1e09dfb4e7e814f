//! # sim — samdrive's town driving simulator
//!
//! Everything a driving policy is trained and judged in, without CARLA. A
//! frame flows world → camera → observation → driver → control → world,
//! and the episode records what the judge needs. The modules, lowest
//! first (each uses only those above it in this list):
//!
//! - [`geom`]: polylines, arcs and oriented boxes.
//! - [`data_error`], [`fsutil`], [`assets`]: errors that name file, line
//!   and field; writes that never leave half a file; where the data lives;
//!   [`shard`]: shard I of N of a long run (collections, benchmarks).
//! - [`town`]: the validated road network and scenery, and the geometry
//!   queries asked of it.
//! - [`route`]: route planning over the lane graph and CARLA's navigation
//!   commands; [`suite`]: the benchmarks' pose lists; [`carla`]: the
//!   importer of CARLA 0.8.4's planner graphs into town files.
//! - [`weather`]: CARLA's 14 weather presets as data.
//! - [`world`]: the simulated world — ego car, traffic, pedestrians,
//!   lights, physics — in fixed 0.1 s frames.
//! - [`camera`] (the projection) and [`render`] (the off-screen wgpu
//!   camera: RGB and segmentation); [`map`]: bird's-eye pictures.
//! - [`driver`]: the interface every driver implements and the
//!   observation it is given, with the rule-computed stop intentions and
//!   waypoints.
//! - [`episode`]: one driving episode — world, route, progress,
//!   infractions; [`judge`]: the benchmarks' verdict on it, frame by
//!   frame (here, not in `bench`, so that anything stepping episodes — the
//!   Python package included — judges them the same way without the
//!   benchmark's network dependencies).
//! - [`expert`]: the rule-based expert and its noise, and its evaluation
//!   over random routes.
//! - [`dataset`] (the training set on disk) and [`collect`] (the
//!   collector that writes it); [`lock`]: one writer per output.

pub mod assets;
pub mod camera;
pub mod carla;
pub mod collect;
pub mod data_error;
pub mod dataset;
pub mod driver;
pub mod episode;
pub mod expert;
pub mod fsutil;
pub mod geom;
pub mod judge;
pub mod judged;
pub mod lock;
pub mod map;
pub mod render;
pub mod route;
pub mod shard;
pub mod suite;
pub mod town;
pub mod weather;
pub mod world;

pub use data_error::DataError;
pub use geom::OrientedBox;
pub use route::{Command, Route};
pub use town::{Surface, Town};
