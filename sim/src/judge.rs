//! CARLA 0.8.4's benchmark rules, frame by frame: arrival, timeout,
//! collision, red-light crossings, and the opposite-lane / off-road
//! infraction counts (`driving_benchmark.py`, `metrics.py`).
//!
//! Units. CARLA accumulates UE4 normal impulses, almost certainly in
//! kg·cm/s; our world reports N·s (kg·m/s). The thresholds below are
//! CARLA's divided by 100: a collision ends a NoCrash episode when a
//! frame adds more than 2 N·s (vehicles, other) or 1.5 N·s (pedestrians),
//! i.e. practically any real contact, as in CARLA.

use crate::world::{Collisions, LightState, Measurements};
use crate::{Surface, Town};
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// Per-frame collision intensity that fails a NoCrash episode, N·s:
/// CARLA's threshold / 2, converted from kg·cm/s.
pub const FAIL_VEHICLES: f64 = 2.0;
/// Same, pedestrians.
pub const FAIL_PEDESTRIANS: f64 = 1.5;
/// Same, everything else.
pub const FAIL_OTHER: f64 = 2.0;
/// CARLA records no collision while the ego moves slower than this, m/s.
pub const MIN_RECORD_SPEED: f64 = 1.0 / 3.6;
/// Frames ignored after a counted light crossing.
pub const LIGHT_DEBOUNCE: u32 = 20;
/// The light must be nearer than this to the ego, m.
pub const LIGHT_RANGE_M: f64 = 6.0;
/// At the frame a crossing is registered the point 3 m ahead of the car's
/// centre is in the junction, so the stop line is at most this far ahead
/// of the centre, m (and at most 3 m less half the car's length ahead of
/// its front bumper).
pub const LINE_AHEAD_M: f64 = 3.0;

/// What a collision was with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Class {
    /// An NPC vehicle.
    Vehicle,
    /// A pedestrian.
    Pedestrian,
    /// Anything else (scenery).
    Other,
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum End {
    /// Within the success distance of the goal.
    Success,
    /// Out of time.
    Timeout,
    /// A collision ended it (NoCrash).
    Collision(Class),
}

/// The rules of one episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rules {
    /// Arrival distance, m (straight line to the goal).
    pub success_m: f64,
    /// Time limit, s.
    pub timeout_s: f64,
    /// Whether a collision ends the episode.
    pub collisions_end: bool,
}

impl Rules {
    /// The rules `benchmark` sets for a route of `route_m` metres: its
    /// arrival distance, its timeout for that length, its collision rule.
    pub fn of(benchmark: &crate::suite::Benchmark, route_m: f64) -> Self {
        Self {
            success_m: benchmark.success_distance_m,
            timeout_s: benchmark.timeout.seconds(route_m),
            collisions_end: benchmark.collisions_end_episode,
        }
    }
}

/// Infraction counts of a finished episode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Red (or yellow) light crossings.
    pub red_lights: u32,
    /// Of those, on yellow.
    #[serde(default)]
    pub yellow_lights: u32,
    /// Of the yellows, those the car could not have avoided: when the light
    /// turned yellow the car was already inside its full-brake stopping
    /// distance of the stop line.
    #[serde(default)]
    pub unavoidable_yellows: u32,
    /// Green light crossings.
    pub green_lights: u32,
    /// Opposite-lane infractions (the share rose by > 0.4 within 10 frames).
    pub otherlane: u32,
    /// Off-road infractions (> 0.3 within 10 frames).
    pub offroad: u32,
    /// Collisions with vehicles, as `metrics.py` counts them.
    pub vehicle_collisions: u32,
    /// With pedestrians.
    pub pedestrian_collisions: u32,
    /// With anything else.
    pub other_collisions: u32,
}

/// Follows one episode.
#[derive(Clone, Debug)]
pub struct Judge {
    rules: Rules,
    goal: DVec2,
    light_skip: u32,
    /// The zone the ego was in last frame: light id, lane direction, position.
    zone: Option<(usize, DVec2, DVec2)>,
    counts: Counts,
    /// Per frame: opposite-lane share, off-road share, and the recorded
    /// vehicle, pedestrian and other collision intensity so far — the
    /// series CARLA's `metrics.py` counts rises in.
    series: [Vec<f64>; 5],
    /// The rises counted in each series so far, kept up to date per frame.
    rises: [Rises; 5],
    recorded: Collisions,
    driven_m: f64,
    last: Option<DVec2>,
    initial_m: Option<f64>,
    final_m: f64,
    /// For each light now yellow: (metres driven, speed) at the first
    /// frame of its yellow.
    yellow_onsets: Vec<Option<(f64, f64)>>,
}

/// Counts the frames i where `x[i] − x[i − skip] > threshold`, skipping
/// `recount` frames after each (CARLA `metrics.py`; its quirk of wrapping
/// `i − skip` to the end of the episode for the first frames is not kept).
pub fn count_rises(x: &[f64], threshold: f64, skip: usize, recount: usize) -> u32 {
    Rises::new(threshold, skip, recount).advance(x)
}

/// [`count_rises`] kept up to date as its series grows: the scan resumes
/// where it stopped (a frame, once looked at, never changes), so counting
/// after every frame — the Python environment reports the counts each
/// step — costs O(1) per frame instead of a rescan of the episode.
#[derive(Clone, Copy, Debug)]
struct Rises {
    threshold: f64,
    skip: usize,
    recount: usize,
    /// The next frame to look at.
    i: usize,
    /// Rises so far.
    n: u32,
}

impl Rises {
    fn new(threshold: f64, skip: usize, recount: usize) -> Self {
        Self {
            threshold,
            skip,
            recount,
            i: skip,
            n: 0,
        }
    }

    /// Looks at the frames of `x` not looked at yet; the count so far.
    fn advance(&mut self, x: &[f64]) -> u32 {
        while self.i < x.len() {
            if x[self.i] - x[self.i - self.skip] > self.threshold {
                self.n += 1;
                self.i += self.recount.max(1);
            } else {
                self.i += 1;
            }
        }
        self.n
    }
}

fn is_junction(town: &Town, p: DVec2) -> bool {
    matches!(town.surface_at(p), Surface::Junction(_))
}

/// CARLA's crossing zone for one frame: the ego outside a junction, the
/// point 3 m ahead along its lane still outside and the point 5 m ahead
/// inside, and its approach's light post within 6 m. The light's id.
pub fn crossing_zone(town: &Town, m: &Measurements) -> Option<(usize, DVec2)> {
    let ego = m.ego?;
    if is_junction(town, ego.pos) {
        return None;
    }
    let hit = town.lane_at(ego.pos)?;
    let (p3, p5) = (ego.pos + hit.dir * 3.0, ego.pos + hit.dir * 5.0);
    if is_junction(town, p3) || !is_junction(town, p5) {
        return None;
    }
    let light = town.lights().iter().find(|l| l.approach == hit.lane)?;
    if light.pos.distance(ego.pos) >= LIGHT_RANGE_M {
        return None;
    }
    Some((light.id, hit.dir))
}

/// In the crossing zone this frame: `Some(true)` when its light is red or
/// yellow (CARLA counts yellow as red).
pub fn light_crossing(town: &Town, m: &Measurements) -> Option<bool> {
    crossing_zone(town, m).map(|(id, _)| m.lights.get(id).is_some_and(|s| *s != LightState::Green))
}

impl Judge {
    /// A judge for an episode towards `goal`.
    pub fn new(rules: Rules, goal: DVec2) -> Self {
        Self {
            rules,
            goal,
            light_skip: 0,
            zone: None,
            counts: Counts::default(),
            series: Default::default(),
            // CARLA's thresholds, lookbacks and recount gaps per series.
            rises: [
                Rises::new(0.4, 10, 20),
                Rises::new(0.3, 10, 20),
                Rises::new(4.0, 10, 30),
                Rises::new(3.0, 5, 100),
                Rises::new(4.0, 10, 20),
            ],
            recorded: Collisions::default(),
            driven_m: 0.0,
            last: None,
            initial_m: None,
            final_m: f64::NAN,
            yellow_onsets: Vec::new(),
        }
    }

    /// Judges the frame just stepped; `Some` when the episode is over.
    pub fn frame(&mut self, town: &Town, m: &Measurements) -> Option<End> {
        let ego = m.ego?;
        let dist = ego.pos.distance(self.goal);
        self.initial_m.get_or_insert(dist);
        self.final_m = dist;
        if let Some(p) = self.last {
            self.driven_m += p.distance(ego.pos);
        }
        self.last = Some(ego.pos);
        self.yellow_onsets.resize(m.lights.len(), None);
        for (onset, state) in self.yellow_onsets.iter_mut().zip(&m.lights) {
            *onset = match state {
                LightState::Yellow => onset.or(Some((self.driven_m, ego.speed))),
                _ => None,
            };
        }
        // Lights. CARLA counts at the first frame in the zone; a car that
        // stops for a red light inside the zone (ours stop at the stop line,
        // which is the junction's edge) would be counted red, and again every
        // 20 frames while it waits. So the crossing is registered when the
        // car leaves the zone towards the junction, with the light's state
        // at that frame.
        let zone = crossing_zone(town, m);
        if self.light_skip > 0 {
            self.light_skip -= 1;
        } else if let Some((id, dir, at)) = self.zone
            && zone.is_none_or(|z| z.0 != id)
            && (ego.pos - at).dot(dir) > 0.0
        {
            let state = m.lights.get(id).copied().unwrap_or(LightState::Green);
            if state != LightState::Green {
                self.counts.red_lights += 1;
                if state == LightState::Yellow {
                    self.counts.yellow_lights += 1;
                    self.counts.unavoidable_yellows += u32::from(self.yellow_unavoidable(id));
                }
            } else {
                self.counts.green_lights += 1;
            }
            self.light_skip = LIGHT_DEBOUNCE;
        }
        self.zone = zone.map(|(id, dir)| (id, dir, ego.pos));
        // Collisions, as the server records them.
        let mut frame = [0.0; 3];
        if ego.speed >= MIN_RECORD_SPEED {
            for (hit, impulse) in &m.hits {
                let k = match hit {
                    crate::world::Hit::Vehicle(_) => 0,
                    crate::world::Hit::Pedestrian(_) => 1,
                    crate::world::Hit::Other => 2,
                };
                frame[k] += impulse.abs();
            }
        }
        self.recorded.vehicles += frame[0];
        self.recorded.pedestrians += frame[1];
        self.recorded.other += frame[2];
        let values = [
            ego.otherlane,
            ego.offroad,
            self.recorded.vehicles,
            self.recorded.pedestrians,
            self.recorded.other,
        ];
        for ((x, r), v) in self.series.iter_mut().zip(&mut self.rises).zip(values) {
            x.push(v);
            r.advance(x);
        }
        // CARLA's order: arrival, timeout, collision.
        if dist < self.rules.success_m {
            return Some(End::Success);
        }
        if m.time > self.rules.timeout_s {
            return Some(End::Timeout);
        }
        if self.rules.collisions_end {
            if frame[0] > FAIL_VEHICLES {
                return Some(End::Collision(Class::Vehicle));
            }
            if frame[1] > FAIL_PEDESTRIANS {
                return Some(End::Collision(Class::Pedestrian));
            }
            if frame[2] > FAIL_OTHER {
                return Some(End::Collision(Class::Other));
            }
        }
        None
    }

    /// Whether light `id`, yellow now, turned yellow when the car was
    /// already too close to stop at full brake: the room its front bumper
    /// had to the stop line then (driven since, plus at most
    /// [`LINE_AHEAD_M`] less half the car's length) was shorter than its
    /// stopping distance at that frame's speed — one frame to react, then
    /// full brake with the resistances at half that speed.
    fn yellow_unavoidable(&self, id: usize) -> bool {
        let Some(Some((driven_then, v))) = self.yellow_onsets.get(id).copied() else {
            return false;
        };
        let spec = crate::world::CarSpec::default();
        let room = self.driven_m - driven_then + LINE_AHEAD_M - spec.size.0 / 2.0;
        let stopping = v * crate::world::FRAME_DT + v * v / (2.0 * spec.max_decel(v / 2.0));
        stopping > room
    }

    /// The infraction counts so far.
    pub fn counts(&self) -> Counts {
        let n = |k: usize| self.rises[k].n;
        Counts {
            otherlane: n(0),
            offroad: n(1),
            vehicle_collisions: n(2),
            pedestrian_collisions: n(3),
            other_collisions: n(4),
            ..self.counts
        }
    }

    /// Metres driven.
    pub fn driven_m(&self) -> f64 {
        self.driven_m
    }

    /// Straight-line distance to the goal at the first and the last frame.
    pub fn distances(&self) -> (f64, f64) {
        (self.initial_m.unwrap_or(f64::NAN), self.final_m)
    }

    /// Accumulated collision intensity as recorded (N·s).
    pub fn intensity(&self) -> Collisions {
        self.recorded
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The full scan of CARLA's rule, as written in `metrics.py`.
    fn rescan(x: &[f64], threshold: f64, skip: usize, recount: usize) -> u32 {
        let (mut i, mut n) = (skip, 0);
        while i < x.len() {
            if x[i] - x[i - skip] > threshold {
                n += 1;
                i += recount.max(1);
            } else {
                i += 1;
            }
        }
        n
    }

    #[test]
    fn counting_frame_by_frame_gives_the_full_scans_count_at_every_frame() {
        // A series with steps, ramps and plateaus (an LCG, no RNG crate).
        let mut state = 12345u64;
        let mut x = Vec::new();
        let mut v = 0.0;
        for _ in 0..3000 {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
            let r = (state >> 33) as f64 / (1u64 << 31) as f64;
            v += if r < 0.02 {
                5.0
            } else if r < 0.1 {
                0.1
            } else {
                0.0
            };
            x.push(v);
        }
        for (thr, skip, recount) in [(4.0, 10, 30), (3.0, 5, 100), (0.4, 10, 20), (0.05, 1, 0)] {
            let mut r = Rises::new(thr, skip, recount);
            let mut total = 0;
            for k in 1..=x.len() {
                total = r.advance(&x[..k]);
                assert_eq!(total, rescan(&x[..k], thr, skip, recount), "prefix {k}");
            }
            assert!(total > 0, "the series has rises for threshold {thr}");
            assert_eq!(count_rises(&x, thr, skip, recount), total);
        }
    }
}
