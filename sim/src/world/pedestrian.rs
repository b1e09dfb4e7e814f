//! Pedestrians: they walk along the middle of the sidewalks at 1–1.6 m/s,
//! turn back or cross the road where a sidewalk meets a junction, and now and
//! then cross mid-block (CARLA's pedestrians jaywalk, which is why SAM has a
//! pedestrian stop intention). A crossing pedestrian keeps walking unless hit.

use glam::DVec2;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::geom::{Polyline, yaw_of};
use crate::town::{Rgb, RoadId, Town};

/// Mean time between mid-block crossings of one pedestrian, s.
pub const JAYWALK_EVERY_S: f64 = 120.0;
/// Chance to cross the road (instead of turning back) at a sidewalk's end.
pub const CROSS_AT_END: f64 = 0.4;
/// A pedestrian steps onto the road only if no car would reach it within
/// this many seconds…
pub const GAP_S: f64 = 5.0;
/// …and none is nearer than this, m. Gap acceptance is what keeps CARLA's
/// autopilot from being hit all the time; it also means the expert sees
/// people on the road ahead rather than under its bumper.
pub const GAP_M: f64 = 10.0;
/// Closing speed assumed for a car that points at a crossing, m/s.
pub const GAP_PULL_AWAY: f64 = 4.0;
/// Radius of a pedestrian's body, m.
pub const RADIUS: f64 = 0.3;

const CLOTHES: [Rgb; 8] = [
    [200, 40, 40],
    [40, 60, 160],
    [30, 30, 30],
    [220, 220, 210],
    [60, 130, 70],
    [230, 160, 40],
    [120, 80, 150],
    [150, 110, 80],
];

/// What a pedestrian is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gait {
    /// Walking along a sidewalk.
    Walk,
    /// Crossing the road; `t` goes from 0 (starting side) to 1.
    Cross {
        /// Progress across.
        t: f64,
    },
    /// Hit by the ego: stays where it is.
    Hit {
        /// Whether it lies on the road.
        on_road: bool,
    },
}

/// One pedestrian.
#[derive(Clone, Debug, PartialEq)]
pub struct Pedestrian {
    /// Road whose sidewalk it is on.
    pub road: RoadId,
    /// Side of the road: +1 left of the road's `from → to` direction, −1 right.
    pub side: f64,
    /// Distance along the road's centre line, m.
    pub s: f64,
    /// Walking direction along the road: +1 or −1.
    pub dir: f64,
    /// Walking speed, m/s.
    pub speed: f64,
    /// Height, m.
    pub height: f64,
    /// Clothing colour.
    pub clothes: Rgb,
    /// What it is doing.
    pub gait: Gait,
    /// Position.
    pub pos: DVec2,
    /// Heading, rad.
    pub yaw: f64,
}

/// All pedestrians, and the sidewalk lines they walk on.
#[derive(Clone, Debug)]
pub struct Walkers {
    /// The pedestrians.
    pub pedestrians: Vec<Pedestrian>,
    centres: Vec<Polyline>,
    /// Distance of the sidewalk's middle from the road centre line, m.
    offset: f64,
    /// Walkable range of `s` per road (sidewalk ends at junction squares).
    range: Vec<(f64, f64)>,
    rng: ChaCha8Rng,
}

impl Walkers {
    /// `count` pedestrians placed on sidewalks, at least 1 m apart.
    pub fn new(
        town: &Town,
        count: usize,
        spawn_rng: &mut ChaCha8Rng,
        walk_rng: ChaCha8Rng,
    ) -> Self {
        let centres: Vec<Polyline> = town
            .roads()
            .iter()
            .map(|r| Polyline::new(r.centre.clone()))
            .collect();
        let range: Vec<(f64, f64)> = town
            .roads()
            .iter()
            .zip(&centres)
            .map(|(r, c)| {
                let h0 = town.junctions()[r.from].half_size + 1.5;
                let h1 = town.junctions()[r.to].half_size + 1.5;
                (h0, c.length() - h1)
            })
            .collect();
        let offset = town.lane_width() + town.sidewalk_width() / 2.0;
        let total: f64 = range.iter().map(|(a, b)| (b - a).max(0.0)).sum();
        let mut w = Self {
            pedestrians: Vec::new(),
            centres,
            offset,
            range,
            rng: walk_rng,
        };
        let mut tries = 0;
        while w.pedestrians.len() < count && tries < count * 50 {
            tries += 1;
            let mut x = spawn_rng.random_range(0.0..total);
            let mut road = 0;
            while x > (w.range[road].1 - w.range[road].0).max(0.0) {
                x -= (w.range[road].1 - w.range[road].0).max(0.0);
                road += 1;
            }
            let mut p = Pedestrian {
                road,
                side: if spawn_rng.random_bool(0.5) {
                    1.0
                } else {
                    -1.0
                },
                s: w.range[road].0 + x,
                dir: if spawn_rng.random_bool(0.5) {
                    1.0
                } else {
                    -1.0
                },
                speed: spawn_rng.random_range(1.0..1.6),
                height: spawn_rng.random_range(1.55..1.95),
                clothes: CLOTHES[spawn_rng.random_range(0..CLOTHES.len())],
                gait: Gait::Walk,
                pos: DVec2::ZERO,
                yaw: 0.0,
            };
            w.place(&mut p);
            if w.pedestrians.iter().all(|q| q.pos.distance(p.pos) >= 1.0) {
                w.pedestrians.push(p);
            }
        }
        w
    }

    fn place(&self, p: &mut Pedestrian) {
        let c = &self.centres[p.road];
        let d = c.direction_at(p.s);
        let n = d.perp();
        match p.gait {
            // A hit pedestrian lies where it was hit.
            Gait::Hit { .. } => {}
            Gait::Cross { t } => {
                p.pos = c.point_at(p.s) + n * self.offset * p.side * (1.0 - 2.0 * t);
                p.yaw = yaw_of(-n * p.side);
            }
            Gait::Walk => {
                p.pos = c.point_at(p.s) + n * self.offset * p.side;
                p.yaw = yaw_of(d * p.dir);
            }
        }
    }

    /// Adds a pedestrian starting to cross road `road` at distance `s`,
    /// from side `side` (+1 left, −1 right of the road's direction).
    pub fn add_crossing(&mut self, road: RoadId, s: f64, side: f64, speed: f64) -> usize {
        let mut p = Pedestrian {
            road,
            side: side.signum(),
            s,
            dir: 1.0,
            speed,
            height: 1.75,
            clothes: CLOTHES[0],
            gait: Gait::Cross { t: 0.0 },
            pos: DVec2::ZERO,
            yaw: 0.0,
        };
        self.place(&mut p);
        self.pedestrians.push(p);
        self.pedestrians.len() - 1
    }

    /// Walks everyone for `dt` seconds; `cars` are the position, heading
    /// (unit) and speed of every vehicle, which crossings give way to.
    pub fn advance(&mut self, dt: f64, cars: &[(DVec2, DVec2, f64)]) {
        let gap = |pos: DVec2| {
            cars.iter().all(|&(c, heading, speed)| {
                let d = pos - c;
                let dist = d.length();
                let towards = if dist > 0.0 {
                    heading.dot(d) / dist
                } else {
                    1.0
                };
                // A car pointing at the crossing may pull away any moment.
                let closing = if towards > 0.5 {
                    (speed * towards).max(GAP_PULL_AWAY)
                } else {
                    speed * towards
                };
                dist >= GAP_M && (closing <= 0.0 || dist / closing > GAP_S)
            })
        };
        let mut peds = std::mem::take(&mut self.pedestrians);
        for p in &mut peds {
            match p.gait {
                Gait::Hit { .. } => {}
                Gait::Cross { t } => {
                    let t = t + p.speed * dt / (2.0 * self.offset);
                    if t >= 1.0 {
                        p.side = -p.side;
                        p.gait = Gait::Walk;
                    } else {
                        p.gait = Gait::Cross { t };
                    }
                }
                Gait::Walk => {
                    let (lo, hi) = self.range[p.road];
                    p.s += p.dir * p.speed * dt;
                    if p.s <= lo || p.s >= hi {
                        p.s = p.s.clamp(lo, hi);
                        p.dir = -p.dir;
                        if self.rng.random_bool(CROSS_AT_END) && gap(p.pos) {
                            p.gait = Gait::Cross { t: 0.0 };
                        }
                    } else if self.rng.random_bool((dt / JAYWALK_EVERY_S).min(1.0)) && gap(p.pos) {
                        p.gait = Gait::Cross { t: 0.0 };
                    }
                }
            }
            self.place(p);
        }
        self.pedestrians = peds;
    }

    /// Positions of the pedestrians that are on the road now.
    pub fn crossing(&self) -> Vec<DVec2> {
        self.pedestrians
            .iter()
            .filter(|p| self.on_road(p))
            .map(|p| p.pos)
            .collect()
    }

    fn on_road(&self, p: &Pedestrian) -> bool {
        match p.gait {
            Gait::Cross { t } => (1.0 - 2.0 * t).abs() * self.offset < self.offset - 1.0,
            Gait::Hit { on_road } => on_road,
            Gait::Walk => false,
        }
    }

    /// Marks pedestrian `i` as hit: it stops where it is.
    pub fn hit(&mut self, i: usize) {
        if !matches!(self.pedestrians[i].gait, Gait::Hit { .. }) {
            let on_road = self.on_road(&self.pedestrians[i]);
            self.pedestrians[i].gait = Gait::Hit { on_road };
        }
    }
}
