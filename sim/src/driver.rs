//! The one interface every driver implements: the expert, the squeeze
//! network and the mimic network all drive through it, so the collector and
//! the benchmark treat them alike.

use serde::{Deserialize, Serialize};

use crate::expert::{Intentions, Waypoints};
use crate::render::CameraImage;
use crate::route::Command;
use crate::world::{Control, World};

/// What a driver is told when an episode starts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeInfo {
    /// Town name.
    pub town: String,
    /// CARLA weather id.
    pub weather: u8,
    /// Start spawn point.
    pub start: usize,
    /// Goal spawn point.
    pub goal: usize,
    /// NPC vehicles.
    pub vehicles: usize,
    /// Pedestrians.
    pub pedestrians: usize,
    /// Scenario seed.
    pub seed: u64,
}

/// What a driver sees in one frame.
///
/// Learned drivers must use only what their paper's input is: the mimic
/// network the camera's RGB and the speed, the squeeze network the
/// segmentation, the intentions and the speed. `world` and `waypoints` are
/// privileged and exist for the expert.
pub struct Observation<'a> {
    /// Forward speed, m/s.
    pub speed: f64,
    /// The camera frame, when the run renders one.
    pub camera: Option<&'a CameraImage>,
    /// Stop intentions computed by the rules (privileged).
    pub intentions: Intentions,
    /// The route's waypoints ahead of the car (privileged).
    pub waypoints: Waypoints,
    /// The whole world (privileged).
    pub world: &'a World,
}

/// A driving policy.
pub trait Driver {
    /// Called once before the first frame of an episode.
    fn reset(&mut self, episode: &EpisodeInfo);
    /// The control for this frame, given what the car sees and the route's
    /// high-level command.
    fn act(&mut self, obs: &Observation, command: Command) -> Control;
    /// Whether `act` needs `obs.camera`: runners render the camera only
    /// for drivers that look (the expert does not).
    fn needs_camera(&self) -> bool {
        false
    }
}
