//! The importer from CARLA 0.8.4's planner graphs to our town files
//! (`sim town import-carla`). CARLA gives only the road centre-line graph on
//! a grid (and, separately, traffic-light positions); the importer turns it
//! into two-lane roads with arc bends, junction areas with curb fillets,
//! connector lanes for every legal movement, one light per approach, spawn
//! points and scenery. The committed `towns/*.ron` are its output.

mod build;
mod builder;
mod numbering;
mod planner_file;
mod scenery_gen;

use std::path::PathBuf;

pub use build::{ImportOptions, ImportReport, import};
pub use numbering::{MIN_SHAPED_ROUTE_M, RouteShape, number_spawns};
pub use planner_file::{Edge, PlannerGraph, carla_to_world, parse_lights, read_lights};

/// Why an import failed.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A file could not be read.
    #[error("{0}: cannot read: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// A line of an input file is malformed.
    #[error("{file}:{line}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The graph cannot be built into a town.
    #[error("{file}: {message}")]
    Graph {
        /// The planner file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The result failed the town's own validation (an importer bug or an
    /// option out of range).
    #[error("the imported town is invalid: {0:?}")]
    Invalid(crate::town::Invalid),
}
