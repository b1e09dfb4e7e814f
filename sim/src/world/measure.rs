//! What the world reports every frame.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::ego::Control;
use super::lights::LightState;
use super::physics::Hit;
use crate::town::JunctionId;

/// Accumulated collision intensity of the ego by class: the sum of contact
/// impulse magnitudes, N·s (CARLA accumulates UE4 normal impulses the same
/// way, in its own units).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Collisions {
    /// With NPC vehicles.
    pub vehicles: f64,
    /// With pedestrians.
    pub pedestrians: f64,
    /// With anything else.
    pub other: f64,
}

/// The ego's state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EgoState {
    /// Position of the car's centre.
    pub pos: DVec2,
    /// Heading, rad.
    pub yaw: f64,
    /// Forward speed, m/s.
    pub speed: f64,
    /// Forward acceleration over the last frame, m/s².
    pub accel: f64,
    /// Control applied (clamped).
    pub control: Control,
    /// Share of the footprint off road (CARLA's `intersection_offroad`).
    pub offroad: f64,
    /// Share of the footprint on the opposite lane (`intersection_otherlane`).
    pub otherlane: f64,
    /// The junction the car's centre is in.
    pub junction: Option<JunctionId>,
}

/// An NPC vehicle's or pedestrian's state (privileged information).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    /// Position.
    pub pos: DVec2,
    /// Heading, rad.
    pub yaw: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Length and width, m.
    pub size: (f64, f64),
}

impl AgentState {
    /// The agent's footprint.
    pub fn footprint(&self) -> crate::geom::OrientedBox {
        crate::geom::OrientedBox {
            centre: self.pos,
            yaw: self.yaw,
            half_extents: DVec2::new(self.size.0, self.size.1) / 2.0,
        }
    }
}

/// One frame's measurements.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Measurements {
    /// Frame number (0 = after spawning).
    pub frame: u64,
    /// Simulated time, s.
    pub time: f64,
    /// The ego, if there is one.
    pub ego: Option<EgoState>,
    /// Accumulated collision intensities.
    pub collisions: Collisions,
    /// What the ego touched this frame, with the impulse (N·s).
    pub hits: Vec<(Hit, f64)>,
    /// State of every traffic light, by light id.
    pub lights: Vec<LightState>,
    /// NPC vehicles.
    pub vehicles: Vec<AgentState>,
    /// Pedestrians.
    pub pedestrians: Vec<AgentState>,
}
