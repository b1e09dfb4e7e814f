//! The one interface every driver implements: the expert, the squeeze
//! network and the mimic network all drive through it, so the collector and
//! the benchmark treat them alike — and what it speaks: the observation,
//! with the privileged parts the rules compute from the world (the stop
//! intentions and the route's waypoints), which the expert drives from and
//! the squeeze network is given.

mod intentions;
mod waypoints;

pub use intentions::{Intentions, intentions};
pub use waypoints::{Waypoints, waypoints};

use serde::{Deserialize, Serialize};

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
///
/// A driver that holds the lane at a fixed throttle, steering towards the
/// expert's waypoint (a privileged input; a learned driver would use the
/// camera instead):
///
/// ```
/// use sim::driver::{Driver, EpisodeInfo, Observation};
/// use sim::route::Command;
/// use sim::world::Control;
///
/// struct Cruise;
///
/// impl Driver for Cruise {
///     fn reset(&mut self, _episode: &EpisodeInfo) {}
///     fn act(&mut self, obs: &Observation, _command: Command) -> Control {
///         Control {
///             steer: (0.7 * obs.waypoints.steer_angle).clamp(-1.0, 1.0),
///             throttle: if obs.speed < 5.0 { 0.5 } else { 0.3 },
///             brake: 0.0,
///         }
///     }
/// }
/// ```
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

/// A driver that decides for many episodes in one call: a network's
/// batched forward pass costs far less per frame than one pass per
/// episode, so the benchmark runs episodes in lockstep and asks once per
/// frame.
///
/// The batch has a fixed width (the runner's `--batch`): entry `k` is the
/// frame of the episode in slot `k`, `None` where the slot is empty (an
/// episode ended, or the queue ran dry). A slot keeps its row, so an
/// episode's inputs sit at the same place in every call.
pub trait BatchDriver {
    /// Called when slot `slot` starts a new episode.
    fn reset(&mut self, slot: usize, episode: &EpisodeInfo);
    /// One control per entry of `frames` (anything for `None`).
    fn act_batch(&mut self, frames: &[Option<(Observation, Command)>]) -> Vec<Control>;
    /// Whether the observations need the camera.
    fn needs_camera(&self) -> bool;
    /// Why the driver cannot go on, once it cannot (a Python policy that
    /// raised, say): the runner stops after that frame, keeping every
    /// episode recorded so far. Drivers that cannot fail keep the default.
    fn failure(&mut self) -> Option<String> {
        None
    }
}

/// Any per-episode [`Driver`] as a [`BatchDriver`]: one driver per slot.
pub struct PerSlot<D> {
    drivers: Vec<D>,
}

impl<D: Driver> PerSlot<D> {
    /// One driver per slot, made by `make`.
    pub fn new(slots: usize, make: impl FnMut() -> D) -> Self {
        Self {
            drivers: std::iter::repeat_with(make).take(slots).collect(),
        }
    }
}

impl<D: Driver> BatchDriver for PerSlot<D> {
    fn reset(&mut self, slot: usize, episode: &EpisodeInfo) {
        self.drivers[slot].reset(episode);
    }

    fn act_batch(&mut self, frames: &[Option<(Observation, Command)>]) -> Vec<Control> {
        frames
            .iter()
            .zip(&mut self.drivers)
            .map(|(f, d)| match f {
                Some((obs, command)) => d.act(obs, *command),
                None => Control::default(),
            })
            .collect()
    }

    fn needs_camera(&self) -> bool {
        self.drivers.first().is_some_and(|d| d.needs_camera())
    }
}
