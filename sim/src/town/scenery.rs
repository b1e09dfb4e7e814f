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

impl Style {
    /// Reads a style file (`towns/style/*.ron`).
    pub fn load(path: &std::path::Path) -> Result<Self, crate::DataError> {
        let src =
            std::fs::read_to_string(path).map_err(|e| crate::DataError::unreadable(path, &e))?;
        Self::from_ron(&src, path)
    }

    /// Parses and checks a style's text; `file` names it in errors. The
    /// scenery generator loops over these ranges and spacings, so each is
    /// bounded: an empty palette, a zero frontage or a spacing of a
    /// micrometre would panic, never end, or plant billions of trees.
    pub fn from_ron(
        src: &str,
        file: impl Into<std::path::PathBuf>,
    ) -> Result<Self, crate::DataError> {
        let file = file.into();
        let st: Style = ron::Options::default()
            .from_str(src)
            .map_err(|e| crate::DataError::ron(file.clone(), &e))?;
        st.check().map_err(|(field, message)| crate::DataError {
            line: crate::data_error::line_of(src, field),
            file,
            field: field.into(),
            message,
        })?;
        Ok(st)
    }

    /// The first field out of its bounds, with what is wrong.
    fn check(&self) -> Result<(), (&'static str, String)> {
        for (field, palette) in [
            ("facades", &self.facades),
            ("roofs", &self.roofs),
            ("foliage", &self.foliage),
        ] {
            if palette.is_empty() || palette.len() > 256 {
                return Err((
                    field,
                    format!("needs 1..=256 colours, has {}", palette.len()),
                ));
            }
        }
        let (lo, hi) = self.storeys;
        if !(1 <= lo && lo <= hi && hi <= 200) {
            return Err((
                "storeys",
                format!(
                    "must be (lo, hi) with 1 <= lo <= hi <= 200, found {:?}",
                    self.storeys
                ),
            ));
        }
        let ranges = [
            ("frontage", self.frontage, 1.0, 1000.0),
            ("depth", self.depth, 1.0, 1000.0),
            ("setback", self.setback, 0.0, 100.0),
            ("gap", self.gap, 0.0, 100.0),
            ("tree_height", self.tree_height, 0.1, 100.0),
        ];
        for (field, (a, b), min, max) in ranges {
            if !(a.is_finite() && b.is_finite() && min <= a && a <= b && b <= max) {
                return Err((
                    field,
                    format!(
                        "must be (lo, hi) with {min} <= lo <= hi <= {max} metres, found ({a}, {b})"
                    ),
                ));
            }
        }
        let scalars = [
            ("storey_height", self.storey_height, 0.5, 20.0, false),
            ("tree_spacing", self.tree_spacing, 1.0, 1000.0, true),
            ("pole_spacing", self.pole_spacing, 1.0, 1000.0, true),
            ("fence_share", self.fence_share, 0.0, 1.0, false),
        ];
        for (field, v, min, max, zero_ok) in scalars {
            let ok = v.is_finite() && ((min..=max).contains(&v) || (zero_ok && v == 0.0));
            if !ok {
                let or0 = if zero_ok { " (or 0 for none)" } else { "" };
                return Err((field, format!("must be in [{min}, {max}]{or0}, found {v}")));
            }
        }
        Ok(())
    }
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
