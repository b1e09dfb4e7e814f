//! The rule-based expert of CARLA 0.8.4's data collector, on our world:
//! the speed and steering controller over the waypoints and stop
//! intentions of [`crate::driver`], and the noise the collector injects.
//!
//! The constants are the original's (`command_follower.py`); where our
//! geometry is exact and CARLA's was read off pixel maps, the rule is kept
//! and its input taken from the town (each rule's doc says how).

mod controller;
pub mod eval;
mod noise;
pub mod runs;

pub use controller::{Expert, TARGET_SPEED_KMH, THROTTLE_MAX};
pub use noise::{EpisodeNoise, NoiseKind, Noiser};
