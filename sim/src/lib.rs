//! # sim — samdrive's town driving simulator
//!
//! Towns rebuilt from CARLA 0.8.4's road graphs ([`town`], imported by
//! [`carla`]), the geometry queries the expert and the benchmarks ask of
//! them, route planning with CARLA's navigation commands ([`route`]), the
//! benchmarks' pose lists ([`suite`]) and bird's-eye maps ([`map`]).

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
pub mod map;
pub mod render;
pub mod route;
pub mod suite;
pub mod town;
pub mod weather;
pub mod world;

pub use data_error::DataError;
pub use geom::OrientedBox;
pub use route::{Command, Route};
pub use town::{Surface, Town};
