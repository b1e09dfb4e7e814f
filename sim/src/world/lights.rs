//! Traffic-light controllers: each junction cycles its approaches, one at a
//! time green (10 s), then yellow (3 s), red otherwise, from a seeded phase.

use rand::RngExt;
use serde::{Deserialize, Serialize};

use super::rng::{Purpose, stream};
use crate::town::{LaneId, Town};

/// Seconds of green per approach.
pub const GREEN_S: f64 = 10.0;
/// Seconds of yellow per approach.
pub const YELLOW_S: f64 = 3.0;

/// A light's colour. The discriminants are CARLA's (GREEN 0, YELLOW 1, RED 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum LightState {
    /// Go.
    Green = 0,
    /// Stop if you can.
    Yellow = 1,
    /// Stop.
    Red = 2,
}

/// All controllers of a town.
#[derive(Clone, Debug)]
pub struct Lights {
    /// For each light: (its junction's cycle offset, its slot in the cycle, slots in the cycle).
    slots: Vec<(f64, usize, usize)>,
    /// Light of each road lane that approaches a junction.
    by_approach: Vec<Option<usize>>,
    states: Vec<LightState>,
    /// Scripted scenes: states held regardless of the cycle.
    held: Vec<Option<LightState>>,
}

impl Lights {
    /// Controllers for `town`, with phase offsets drawn from `seed`.
    pub fn new(town: &Town, seed: u64) -> Self {
        let mut rng = stream(seed, Purpose::Lights);
        let offsets: Vec<f64> = town
            .junctions()
            .iter()
            .map(|j| {
                let n = town.lights_of(j.id).count().max(1);
                rng.random_range(0.0..n as f64 * (GREEN_S + YELLOW_S))
            })
            .collect();
        let mut slots = Vec::new();
        let mut by_approach = vec![None; town.lanes().len()];
        for l in town.lights() {
            let group: Vec<usize> = town.lights_of(l.junction).map(|x| x.id).collect();
            let slot = group.iter().position(|&x| x == l.id).unwrap_or(0);
            slots.push((offsets[l.junction], slot, group.len()));
            by_approach[l.approach] = Some(l.id);
        }
        let mut lights = Self {
            states: vec![LightState::Red; slots.len()],
            held: vec![None; slots.len()],
            slots,
            by_approach,
        };
        lights.update(0.0);
        lights
    }

    /// Sets every light's state for simulated time `t` (seconds).
    pub fn update(&mut self, t: f64) {
        let period = GREEN_S + YELLOW_S;
        for (i, &(offset, slot, n)) in self.slots.iter().enumerate() {
            let phase = (t + offset).rem_euclid(period * n as f64);
            let start = slot as f64 * period;
            self.states[i] = if let Some(h) = self.held[i] {
                h
            } else if phase >= start && phase < start + GREEN_S {
                LightState::Green
            } else if phase >= start + GREEN_S && phase < start + period {
                LightState::Yellow
            } else {
                LightState::Red
            };
        }
    }

    /// Scripted scenes: holds light `id` at `state` (`None` returns it to
    /// its cycle) from now on.
    pub fn hold(&mut self, id: usize, state: Option<LightState>) {
        self.held[id] = state;
        if let Some(s) = state {
            self.states[id] = s;
        }
    }

    /// State of every light, by light id.
    pub fn states(&self) -> &[LightState] {
        &self.states
    }

    /// The light controlling road lane `lane` where it meets a junction, if any.
    pub fn light_of(&self, lane: LaneId) -> Option<usize> {
        self.by_approach.get(lane).copied().flatten()
    }

    /// State of the light controlling `lane`, if it has one.
    pub fn approach_state(&self, lane: LaneId) -> Option<LightState> {
        self.light_of(lane).map(|l| self.states[l])
    }
}
