//! Towns: the validated road network (junctions, roads, lanes, traffic
//! lights, spawn points), the scenery beside it, and the geometry queries
//! that everything else asks of it.
//!
//! A town is data (`towns/*.ron`, written by [`crate::carla`]'s importer);
//! [`Town::load`] checks every reference and every geometric promise the
//! rest of the simulator relies on, and builds a spatial index.

mod error;
mod index;
mod parts;
mod scenery;
mod stats;
mod surface;
mod validate;

use std::path::{Path, PathBuf};

use glam::DVec2;
use serde::{Deserialize, Serialize};

pub use error::{Invalid, TownError};
pub use parts::{
    Arm, Junction, JunctionId, Lane, LaneId, LaneKind, Light, Movement, Road, RoadId, SpawnPoint,
};
pub use scenery::{Building, Fence, Pole, PoleKind, Rgb, Scenery, Style, Tree};
pub use stats::TownStats;
pub use surface::{Fractions, LaneHit, Surface};

/// The contents of a town file, exactly as serialised.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename = "Town")]
pub struct TownData {
    /// Town name, e.g. `Town01`.
    pub name: String,
    /// Where the layout comes from (provenance).
    pub source: String,
    /// Width of one lane, metres.
    pub lane_width: f64,
    /// Width of the sidewalk on each side of a road, metres.
    pub sidewalk_width: f64,
    /// Radius of the curb where two perpendicular arms of a junction meet.
    pub curb_radius: f64,
    /// Junctions.
    pub junctions: Vec<Junction>,
    /// Roads.
    pub roads: Vec<Road>,
    /// Lanes: road lanes and junction connectors.
    pub lanes: Vec<Lane>,
    /// Traffic lights, one per junction approach.
    pub lights: Vec<Light>,
    /// Numbered start poses.
    pub spawn_points: Vec<SpawnPoint>,
    /// Buildings, trees, poles, fences and the town's style.
    pub scenery: Scenery,
}

/// A curb fillet: where two perpendicular arms of a junction meet, the road
/// surface is rounded with this circle's complement.
#[derive(Clone, Copy, Debug)]
struct Fillet {
    /// Junction centre.
    origin: DVec2,
    /// The two arm directions.
    a: DVec2,
    b: DVec2,
    /// Centre of the curb circle.
    centre: DVec2,
}

/// A validated town with its spatial index.
#[derive(Clone, Debug)]
pub struct Town {
    data: TownData,
    grid: index::Grid,
    fillets: Vec<Vec<Fillet>>,
}

impl Town {
    /// Reads and validates a town file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, TownError> {
        let path = path.as_ref();
        let src = std::fs::read_to_string(path).map_err(|e| TownError::unreadable(path, &e))?;
        Self::from_ron(&src, path)
    }

    /// Parses and validates a town from RON text; `file` names it in errors.
    pub fn from_ron(src: &str, file: impl Into<PathBuf>) -> Result<Self, TownError> {
        let file = file.into();
        let data: TownData = ron::Options::default()
            .from_str(src)
            .map_err(|e| TownError::ron(file.clone(), &e))?;
        Self::from_data(data).map_err(|e| e.into_error(file, Some(src)))
    }

    /// Validates town data built in memory (e.g. by the importer).
    pub fn from_data(mut data: TownData) -> Result<Self, Invalid> {
        for lane in &mut data.lanes {
            lane.derive();
            lane.predecessors.clear();
        }
        validate::structure(&data)?;
        let n = data.lanes.len();
        for i in 0..n {
            for k in 0..data.lanes[i].successors.len() {
                let s = data.lanes[i].successors[k];
                data.lanes[s].predecessors.push(i);
            }
        }
        let town = Self::index(data);
        validate::geometry(&town)?;
        Ok(town)
    }

    fn index(data: TownData) -> Self {
        let mut segments = Vec::new();
        for road in &data.roads {
            for w in road.centre.windows(2) {
                let d = w[1] - w[0];
                if d.length() > 0.0 {
                    segments.push(index::CentreSegment {
                        a: w[0],
                        dir: d.normalize(),
                        len: d.length(),
                        road: road.id as u32,
                    });
                }
            }
        }
        let half_road = data.lane_width;
        let reach = half_road + data.sidewalk_width;
        let squares: Vec<(DVec2, f64)> = data
            .junctions
            .iter()
            .map(|j| (j.centre, j.half_size))
            .collect();
        let grid = index::Grid::build(segments, reach, &squares);
        let fillets = data
            .junctions
            .iter()
            .map(|j| {
                let mut out = Vec::new();
                for (i, a) in j.arms.iter().enumerate() {
                    for b in &j.arms[i + 1..] {
                        if a.dir.dot(b.dir).abs() < 1e-6 {
                            out.push(Fillet {
                                origin: j.centre,
                                a: a.dir,
                                b: b.dir,
                                centre: j.centre + (a.dir + b.dir) * (half_road + data.curb_radius),
                            });
                        }
                    }
                }
                out
            })
            .collect();
        Self {
            data,
            grid,
            fillets,
        }
    }

    /// Serialises the town as the RON our files use: one field per line,
    /// point lists on one line, so errors can name a line.
    pub fn to_ron(&self) -> String {
        data_to_ron(&self.data)
    }

    /// Writes the town atomically (temporary file, then rename).
    pub fn save(&self, path: impl AsRef<Path>) -> std::io::Result<()> {
        crate::fsutil::write_atomic(path.as_ref(), self.to_ron().as_bytes())
    }

    /// The raw data.
    pub fn data(&self) -> &TownData {
        &self.data
    }
    /// Town name.
    pub fn name(&self) -> &str {
        &self.data.name
    }
    /// Junctions.
    pub fn junctions(&self) -> &[Junction] {
        &self.data.junctions
    }
    /// Roads.
    pub fn roads(&self) -> &[Road] {
        &self.data.roads
    }
    /// Lanes (road lanes, then junction connectors).
    pub fn lanes(&self) -> &[Lane] {
        &self.data.lanes
    }
    /// One lane.
    pub fn lane(&self, id: LaneId) -> &Lane {
        &self.data.lanes[id]
    }
    /// Traffic lights.
    pub fn lights(&self) -> &[Light] {
        &self.data.lights
    }
    /// Lights of one junction (its controller's group).
    pub fn lights_of(&self, junction: JunctionId) -> impl Iterator<Item = &Light> {
        self.data
            .lights
            .iter()
            .filter(move |l| l.junction == junction)
    }
    /// Spawn points.
    pub fn spawn_points(&self) -> &[SpawnPoint] {
        &self.data.spawn_points
    }
    /// Scenery.
    pub fn scenery(&self) -> &Scenery {
        &self.data.scenery
    }
    /// Width of one lane, metres.
    pub fn lane_width(&self) -> f64 {
        self.data.lane_width
    }
    /// Width of a sidewalk, metres.
    pub fn sidewalk_width(&self) -> f64 {
        self.data.sidewalk_width
    }
    /// Area the spatial index covers (min, max corner); everything outside is off road.
    pub fn bounds(&self) -> (DVec2, DVec2) {
        self.grid.bounds()
    }
}

/// RON text of town data in our layout.
pub fn data_to_ron(data: &TownData) -> String {
    let cfg = ron::ser::PrettyConfig::new()
        .depth_limit(3)
        .indentor("  ".to_string());
    let mut s = ron::Options::default()
        .to_string_pretty(data, cfg)
        .expect("town data always serialises");
    s.push('\n');
    s
}
