//! What a video needs of an episode as it runs, kept frame by frame beside
//! it; drawn into GIFs by [`crate::video`] only when the episode ends and
//! its video is wanted.

use std::collections::VecDeque;

use sim::render::CameraImage;

/// Frames kept: the last 30 s at 2 frames per second.
const KEEP: usize = 60;
/// Every fifth frame of the simulation's 10 Hz is kept.
const EVERY: u64 = 5;

/// What a video needs of an episode as it runs: every fifth frame's
/// measurements, command and camera image, the last 30 s of them. Cheap
/// to keep beside every episode of a lockstep batch (no drawing until the
/// episode ends and its video is wanted).
#[derive(Default)]
pub struct Tape {
    pub(crate) frames: VecDeque<(sim::world::Measurements, sim::Command)>,
    pub(crate) cams: VecDeque<CameraImage>,
}

impl Tape {
    /// Takes the frame just stepped, if it is one the video shows.
    pub fn frame(&mut self, ep: &sim::episode::Episode, cam: Option<&CameraImage>) {
        let m = ep.world().measurements();
        if !m.frame.is_multiple_of(EVERY) {
            return;
        }
        self.frames.push_back((m.clone(), ep.command()));
        if let Some(cam) = cam {
            self.cams.push_back(cam.clone());
        }
        while self.frames.len() > KEEP {
            self.frames.pop_front();
        }
        while self.cams.len() > KEEP {
            self.cams.pop_front();
        }
    }
}
