//! What stands beside the roads: buildings on their lots, trees, poles and
//! fences, plus the town's visual style. The camera draws these; the world
//! turns them into static colliders (CARLA's "other" collision class). The
//! style is what makes Town02 look like a different town from Town01.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// An sRGB colour.
pub type Rgb = [u8; 3];

/// Per-town look and the ranges scenery is drawn from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Style {
    /// Short name of the style.
    pub name: String,
    /// Bare ground between lots.
    pub ground: Rgb,
    /// Lawns in front of buildings.
    pub grass: Rgb,
    /// Road surface.
    pub asphalt: Rgb,
    /// Lane markings.
    pub marking: Rgb,
    /// Sidewalk paving.
    pub sidewalk: Rgb,
    /// Curb stones.
    pub curb: Rgb,
    /// Facade colours buildings choose from.
    pub facades: Vec<Rgb>,
    /// Roof colours buildings choose from.
    pub roofs: Vec<Rgb>,
    /// Window glass.
    pub window: Rgb,
    /// Foliage colours trees choose from.
    pub foliage: Vec<Rgb>,
    /// Range of storeys per building.
    pub storeys: (u32, u32),
    /// Height of one storey, metres.
    pub storey_height: f64,
    /// Range of a lot's frontage along the road, metres.
    pub frontage: (f64, f64),
    /// Range of a building's depth away from the road, metres.
    pub depth: (f64, f64),
    /// Range of the setback between sidewalk and facade, metres.
    pub setback: (f64, f64),
    /// Range of the gap between neighbouring buildings, metres.
    pub gap: (f64, f64),
    /// Distance between street trees along a sidewalk, metres (0 = none).
    pub tree_spacing: f64,
    /// Range of tree heights, metres.
    pub tree_height: (f64, f64),
    /// Distance between street lamps along a sidewalk, metres.
    pub pole_spacing: f64,
    /// Share of lots with a fence along their front, in [0, 1].
    pub fence_share: f64,
}

/// A building on its lot: a box with a flat roof.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Building {
    /// Footprint centre.
    pub centre: DVec2,
    /// Footprint size: along its front, and depth.
    pub size: DVec2,
    /// Direction of its front's length axis, radians.
    pub yaw: f64,
    /// Height, metres.
    pub height: f64,
    /// Index into [`Style::facades`].
    pub facade: u8,
    /// Index into [`Style::roofs`].
    pub roof: u8,
    /// Window columns per 10 m of facade (0 = blank walls).
    pub windows: u8,
}

/// A tree: trunk and round crown.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tree {
    /// Trunk position.
    pub pos: DVec2,
    /// Total height, metres.
    pub height: f64,
    /// Crown radius, metres.
    pub crown: f64,
    /// Index into [`Style::foliage`].
    pub foliage: u8,
}

/// What a pole carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PoleKind {
    /// A street lamp.
    Lamp,
    /// A traffic sign.
    Sign,
}

/// A thin vertical post on the sidewalk.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pole {
    /// Position.
    pub pos: DVec2,
    /// Height, metres.
    pub height: f64,
    /// What it carries.
    pub kind: PoleKind,
}

/// A straight fence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fence {
    /// One end.
    pub from: DVec2,
    /// The other end.
    pub to: DVec2,
    /// Height, metres.
    pub height: f64,
}

/// Everything off the road.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenery {
    /// The town's look.
    pub style: Style,
    /// Buildings.
    pub buildings: Vec<Building>,
    /// Trees.
    pub trees: Vec<Tree>,
    /// Lamps and signs.
    pub poles: Vec<Pole>,
    /// Fences.
    pub fences: Vec<Fence>,
}
