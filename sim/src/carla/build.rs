//! From the planner graph to a town: the import's options and report, the
//! order of its phases (in [`super::builder`]), and the finishing steps
//! that need a validated town: rounding, spawn numbering and scenery.

use glam::DVec2;

use super::builder::Builder;
use super::numbering::{RouteShape, number_spawns};
use super::{ImportError, PlannerGraph, scenery_gen};
use crate::town::{SpawnPoint, Style, Town, TownData};

/// Choices the importer makes that CARLA's graph does not fix.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// Town name.
    pub name: String,
    /// Lane width, metres (CARLA: ≈ 4.0).
    pub lane_width: f64,
    /// Sidewalk width, metres.
    pub sidewalk_width: f64,
    /// Half the side of a junction square, metres.
    pub junction_half_size: f64,
    /// Curb radius at junction corners, metres.
    pub curb_radius: f64,
    /// Centre-line radius of the 90° bends between junctions, metres.
    pub corner_radius: f64,
    /// How many spawn points to place.
    pub spawn_points: usize,
    /// Keep spawn points this far from junction areas, metres.
    pub spawn_margin: f64,
    /// CARLA's traffic-light positions (our frame), if known.
    pub lights: Option<Vec<DVec2>>,
    /// Visual style and scenery ranges.
    pub style: Style,
    /// Seed for scenery placement and spawn numbering.
    pub seed: u64,
    /// Route shapes the spawn numbering must give (CoRL2017's straight and
    /// one-turn pairs).
    pub shapes: Vec<RouteShape>,
}

impl ImportOptions {
    /// Defaults measured on CARLA's lane maps, for a town called `name`.
    pub fn new(name: &str, style: Style) -> Self {
        Self {
            name: name.to_string(),
            lane_width: 4.0,
            sidewalk_width: 3.0,
            junction_half_size: 8.0,
            curb_radius: 4.0,
            corner_radius: 12.0,
            spawn_points: 152,
            spawn_margin: 6.0,
            lights: None,
            style,
            seed: 1,
            shapes: Vec::new(),
        }
    }
}

/// What the importer did that a user should know.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImportReport {
    /// Lights placed at CARLA's positions.
    pub lights_matched: usize,
    /// Lights placed at the default position (no CARLA light near).
    pub lights_defaulted: usize,
    /// CARLA lights that matched no approach.
    pub lights_unused: Vec<DVec2>,
    /// Distance between consecutive spawn points along lanes, metres.
    pub spawn_spacing: f64,
    /// Route shapes asked for, and how many of them the numbering missed.
    pub shapes: (usize, usize),
}

/// Builds a town from a planner graph.
pub fn import(
    graph: &PlannerGraph,
    opts: &ImportOptions,
) -> Result<(Town, ImportReport), ImportError> {
    let mut b = Builder::new(graph, opts);
    b.find_junctions()?;
    b.trace_roads()?;
    b.shape_roads()?;
    b.road_lanes();
    b.junction_arms();
    b.connectors()?;
    b.place_lights();
    b.place_spawn_points()?;
    let (mut data, mut report) = b.into_data();
    round_data(&mut data);
    let bare = Town::from_data(data).map_err(ImportError::Invalid)?;
    let bare = renumber_spawns(bare, opts, &mut report)?;
    let town = add_scenery(bare, opts)?;
    Ok((town, report))
}

/// Renumbers the spawn points so the numbering gives the route shapes asked
/// for (CoRL2017 names its routes by spawn number); planning those routes
/// needs the validated town, so this runs after the first validation.
fn renumber_spawns(
    bare: Town,
    opts: &ImportOptions,
    report: &mut ImportReport,
) -> Result<Town, ImportError> {
    let (slot, missed) = number_spawns(&bare, &opts.shapes, opts.seed);
    report.shapes = (opts.shapes.len(), missed);
    let mut data = bare.data().clone();
    let slots = std::mem::take(&mut data.spawn_points);
    data.spawn_points = slot
        .iter()
        .enumerate()
        .map(|(id, &s)| SpawnPoint {
            id,
            ..slots[s].clone()
        })
        .collect();
    Town::from_data(data).map_err(ImportError::Invalid)
}

/// Adds the seeded scenery, which is placed around the finished town's
/// roads and sidewalks, then rounds and validates the result once more.
fn add_scenery(bare: Town, opts: &ImportOptions) -> Result<Town, ImportError> {
    let scenery = scenery_gen::generate(&bare, &opts.style, opts.seed);
    let mut data = bare.data().clone();
    data.scenery = scenery;
    round_data(&mut data);
    Town::from_data(data).map_err(ImportError::Invalid)
}

/// Rounds coordinates to 0.1 mm (angles to µrad) so town files stay
/// readable and diff well; far below anything the simulator can tell.
fn round_data(d: &mut TownData) {
    let r = |x: &mut f64, q: f64| *x = (*x * q).round() / q;
    let rv = |v: &mut DVec2| {
        v.x = (v.x * 1e4).round() / 1e4;
        v.y = (v.y * 1e4).round() / 1e4;
    };
    for j in &mut d.junctions {
        rv(&mut j.centre);
    }
    for road in &mut d.roads {
        road.centre.iter_mut().for_each(rv);
    }
    for l in &mut d.lanes {
        l.points.iter_mut().for_each(rv);
    }
    for l in &mut d.lights {
        rv(&mut l.pos);
        r(&mut l.yaw, 1e6);
    }
    for s in &mut d.spawn_points {
        rv(&mut s.pos);
        r(&mut s.s, 1e4);
        r(&mut s.yaw, 1e6);
    }
    let sc = &mut d.scenery;
    for b in &mut sc.buildings {
        rv(&mut b.centre);
        rv(&mut b.size);
        r(&mut b.yaw, 1e6);
        r(&mut b.height, 1e4);
    }
    for t in &mut sc.trees {
        rv(&mut t.pos);
        r(&mut t.height, 1e4);
        r(&mut t.crown, 1e4);
    }
    for p in &mut sc.poles {
        rv(&mut p.pos);
    }
    for f in &mut sc.fences {
        rv(&mut f.from);
        rv(&mut f.to);
    }
}
