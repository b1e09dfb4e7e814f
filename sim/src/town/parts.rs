//! The parts a town file lists: junctions, roads, lanes, traffic lights and
//! spawn points. Each is plain data as written in `towns/*.ron`; what can be
//! derived (lengths, predecessors, the spatial index) is computed on load.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::geom::Polyline;

/// Index of a junction in [`crate::town::Town::junctions`].
pub type JunctionId = usize;
/// Index of a road in [`crate::town::Town::roads`].
pub type RoadId = usize;
/// Index of a lane in [`crate::town::Town::lanes`].
pub type LaneId = usize;

/// A place where three or more roads meet. Its area is the square of side
/// `2 × half_size` around `centre`, clipped to the road surface: there lanes
/// have no single direction, so (as in CARLA) it never counts as the
/// opposite lane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Junction {
    /// Equal to its index in the list.
    pub id: JunctionId,
    /// Where the road centre lines meet.
    pub centre: DVec2,
    /// Half the side of the junction square, metres.
    pub half_size: f64,
    /// The roads leaving the junction, one per approach.
    pub arms: Vec<Arm>,
}

/// One road leaving a junction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    /// The road.
    pub road: RoadId,
    /// Unit direction from the junction centre along the road.
    pub dir: DVec2,
}

/// A two-lane road between two junctions. Its centre line runs from one
/// junction centre to the other, through any bends on the way.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Road {
    /// Equal to its index in the list.
    pub id: RoadId,
    /// Junction at the first centre-line point.
    pub from: JunctionId,
    /// Junction at the last centre-line point.
    pub to: JunctionId,
    /// Centre line (bends sampled as fine polylines).
    pub centre: Vec<DVec2>,
    /// The lane that drives from `from` to `to` (on the right of the centre line).
    pub forward: LaneId,
    /// The lane that drives from `to` to `from`.
    pub backward: LaneId,
}

/// Turn a junction connector makes, as CARLA's planner names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Movement {
    /// Turn left.
    Left,
    /// Turn right.
    Right,
    /// Go straight through.
    Straight,
}

/// What a lane belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum LaneKind {
    /// One direction of a road, between two junction areas.
    Road {
        /// The road.
        road: RoadId,
        /// Whether it drives in the road's `from → to` direction.
        forward: bool,
    },
    /// A path through a junction from one approach to another arm.
    Connector {
        /// The junction.
        junction: JunctionId,
        /// Which way it turns.
        movement: Movement,
    },
}

/// A lane centre line in its driving direction, with the lanes a car may
/// continue into at its end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lane {
    /// Equal to its index in the list.
    pub id: LaneId,
    /// Road lane or junction connector.
    pub kind: LaneKind,
    /// Centre line in the driving direction.
    pub points: Vec<DVec2>,
    /// Lanes that start where this one ends.
    pub successors: Vec<LaneId>,
    /// Centre line with arc length (derived).
    #[serde(skip)]
    pub line: Polyline,
    /// Lanes that end where this one starts (derived).
    #[serde(skip)]
    pub predecessors: Vec<LaneId>,
}

impl Lane {
    /// A lane from its parts; derived fields are filled by [`Lane::derive`].
    pub fn new(id: LaneId, kind: LaneKind, points: Vec<DVec2>, successors: Vec<LaneId>) -> Self {
        let mut lane = Self {
            id,
            kind,
            points,
            successors,
            line: Polyline::default(),
            predecessors: Vec::new(),
        };
        lane.derive();
        lane
    }

    /// Recomputes the arc-length polyline from `points`.
    pub fn derive(&mut self) {
        self.line = Polyline::new(self.points.clone());
    }

    /// Length of the centre line, metres.
    pub fn length(&self) -> f64 {
        self.line.length()
    }

    /// The junction this lane crosses, if it is a connector.
    pub fn junction(&self) -> Option<JunctionId> {
        match self.kind {
            LaneKind::Connector { junction, .. } => Some(junction),
            LaneKind::Road { .. } => None,
        }
    }
}

/// A traffic light facing one approach of a junction. Lights of the same
/// junction form its group (one controller cycles them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Equal to its index in the list.
    pub id: usize,
    /// The junction it controls.
    pub junction: JunctionId,
    /// The road lane whose traffic it stops (ends at the junction).
    pub approach: LaneId,
    /// Position of the post, metres.
    pub pos: DVec2,
    /// Direction the lamps face (towards the approaching traffic), radians.
    pub yaw: f64,
}

/// A pose where the ego (or an NPC) may start: on a lane centre, facing
/// along it. Numbered as benchmark pose lists index them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpawnPoint {
    /// Equal to its index in the list.
    pub id: usize,
    /// The lane it stands on.
    pub lane: LaneId,
    /// Distance along the lane, metres.
    pub s: f64,
    /// Position, metres.
    pub pos: DVec2,
    /// Heading, radians.
    pub yaw: f64,
}
