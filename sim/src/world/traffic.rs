//! NPC vehicles and their autopilot: they follow lanes at about 30 km/h,
//! pick a random legal movement at each junction, keep a safe gap (the
//! intelligent driver model), stop for red and yellow lights, for crossing
//! pedestrians and before a junction they could not clear, and are put back
//! at a free spawn point if they stay stuck.

use glam::DVec2;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::lights::{LightState, Lights};
use crate::geom::{Polyline, yaw_of};
use crate::town::{LaneId, LaneKind, Movement, Rgb, Town};

/// Comfortable deceleration, m/s².
const COMFORT_DECEL: f64 = 3.0;
/// Maximum acceleration, m/s².
const ACCEL: f64 = 1.5;
/// Bumper-to-bumper gap kept when stopped, m.
const MIN_GAP: f64 = 2.5;
/// Time headway, s.
const HEADWAY: f64 = 1.2;
/// Lateral acceleration allowed through junction turns, m/s².
const TURN_LATERAL: f64 = 2.0;
/// How far ahead a vehicle looks, m.
const LOOKAHEAD: f64 = 60.0;
/// Length of a frame, s.
const FRAME: f64 = super::FRAME_DT;
/// A vehicle stuck this long (not at a red light) is respawned, s.
const STUCK_S: f64 = 60.0;

/// Body styles: (length range, width range, height).
/// A body style: ranges of length and width, and the height, m.
type Body = ((f64, f64), (f64, f64), f64);
const BODIES: [Body; 4] = [
    ((3.7, 4.1), (1.65, 1.75), 1.45), // hatchback
    ((4.4, 4.9), (1.75, 1.85), 1.45), // sedan
    ((4.5, 4.9), (1.85, 2.0), 1.75),  // SUV
    ((5.0, 5.4), (1.95, 2.1), 2.1),   // van
];
const PAINTS: [Rgb; 8] = [
    [200, 30, 30],
    [230, 230, 230],
    [30, 30, 35],
    [40, 80, 170],
    [150, 150, 155],
    [220, 180, 40],
    [40, 120, 60],
    [120, 60, 30],
];

/// One NPC vehicle.
#[derive(Clone, Debug, PartialEq)]
pub struct Vehicle {
    /// Lane it drives on.
    pub lane: LaneId,
    /// Distance of its centre along the lane, m.
    pub s: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Its preferred cruising speed, m/s.
    pub cruise: f64,
    /// Lanes it will take next (at least one).
    pub plan: Vec<LaneId>,
    /// The lane it came from, which its tail may still be on.
    pub prev: Option<LaneId>,
    /// Length, width, height, m.
    pub size: (f64, f64, f64),
    /// Body style index.
    pub body: u8,
    /// Paint.
    pub paint: Rgb,
    /// Position of its centre.
    pub pos: DVec2,
    /// Heading, rad.
    pub yaw: f64,
    /// Time it last moved, s.
    pub moved_at: f64,
    /// Set when it was put back at a spawn point.
    pub respawns: u32,
    /// A parked vehicle never moves (scripted scenes).
    pub parked: bool,
    accel: f64,
}

impl Vehicle {
    /// A vehicle standing at distance `s` on `lane`.
    fn new(
        town: &Town,
        lane: LaneId,
        s: f64,
        size: (f64, f64, f64),
        body: u8,
        paint: Rgb,
        cruise: f64,
    ) -> Self {
        let line = &town.lane(lane).line;
        Self {
            lane,
            s,
            speed: 0.0,
            cruise,
            plan: Vec::new(),
            prev: None,
            size,
            body,
            paint,
            pos: line.point_at(s),
            yaw: yaw_of(line.direction_at(s)),
            moved_at: 0.0,
            respawns: 0,
            parked: false,
            accel: 0.0,
        }
    }
}

/// What NPC vehicles react to besides each other.
pub struct Obstacles<'a> {
    /// The ego's lane position and length, if it is on a lane.
    pub ego: Option<(LaneId, f64, f64)>,
    /// Pedestrians on the road.
    pub crossing: &'a [DVec2],
}

/// All NPC vehicles.
#[derive(Clone, Debug)]
pub struct Traffic {
    /// The vehicles.
    pub vehicles: Vec<Vehicle>,
    rng: ChaCha8Rng,
    /// For each connector lane, the connectors of its junction it crosses.
    conflicts: Vec<Vec<LaneId>>,
    /// For each connector lane, the other connectors from the same approach:
    /// their first metres overlap ours.
    siblings: Vec<Vec<LaneId>>,
    /// Per lane, (s, half length, vehicle) of the vehicles on it, rebuilt each frame.
    occupancy: Vec<Vec<(f64, f64, usize)>>,
    /// Per connector, the vehicles about to enter it (front over the stop
    /// line, or crossing it this frame), rebuilt each frame.
    entering: Vec<Vec<usize>>,
}

fn crosses(a: &Polyline, b: &Polyline) -> bool {
    let (pa, pb) = (a.points(), b.points());
    for x in pa.windows(2) {
        for y in pb.windows(2) {
            let (p, r) = (x[0], x[1] - x[0]);
            let (q, s) = (y[0], y[1] - y[0]);
            let den = r.perp_dot(s);
            if den.abs() < 1e-12 {
                continue;
            }
            let t = (q - p).perp_dot(s) / den;
            let u = (q - p).perp_dot(r) / den;
            if (0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u) {
                return true;
            }
        }
    }
    false
}

impl Traffic {
    /// Vehicles at the given spawn points, with sizes, paints and speeds from `spawn_rng`.
    pub fn new(
        town: &Town,
        spawns: &[usize],
        spawn_rng: &mut ChaCha8Rng,
        route_rng: ChaCha8Rng,
    ) -> Self {
        let mut conflicts = vec![Vec::new(); town.lanes().len()];
        let mut siblings = vec![Vec::new(); town.lanes().len()];
        for j in town.junctions() {
            let conns: Vec<LaneId> = town.connectors_of(j.id).collect();
            for &a in &conns {
                for &b in &conns {
                    let (la, lb) = (town.lane(a), town.lane(b));
                    let same_start = la.predecessors == lb.predecessors;
                    if a != b
                        && !same_start
                        && (la.successors == lb.successors || crosses(&la.line, &lb.line))
                    {
                        conflicts[a].push(b);
                    }
                    if a != b && same_start {
                        siblings[a].push(b);
                    }
                }
            }
        }
        let mut t = Self {
            vehicles: Vec::new(),
            rng: route_rng,
            conflicts,
            siblings,
            occupancy: vec![Vec::new(); town.lanes().len()],
            entering: vec![Vec::new(); town.lanes().len()],
        };
        for &sp in spawns {
            let p = &town.spawn_points()[sp];
            let body = spawn_rng.random_range(0..BODIES.len());
            let ((l0, l1), (w0, w1), h) = BODIES[body];
            let size = (
                spawn_rng.random_range(l0..l1),
                spawn_rng.random_range(w0..w1),
                h,
            );
            let paint = PAINTS[spawn_rng.random_range(0..PAINTS.len())];
            let cruise = 30.0 / 3.6 * spawn_rng.random_range(0.85..1.1);
            let mut v = Vehicle::new(town, p.lane, p.s, size, body as u8, paint, cruise);
            t.extend_plan(town, &mut v);
            t.vehicles.push(v);
        }
        t
    }

    /// Adds a vehicle that stays where it is, at distance `s` on `lane`.
    pub fn add_parked(
        &mut self,
        town: &Town,
        lane: LaneId,
        s: f64,
        size: (f64, f64, f64),
    ) -> usize {
        let mut v = Vehicle::new(town, lane, s, size, 1, PAINTS[0], 0.0);
        v.parked = true;
        self.extend_plan(town, &mut v);
        self.vehicles.push(v);
        self.vehicles.len() - 1
    }

    fn extend_plan(&mut self, town: &Town, v: &mut Vehicle) {
        while v.plan.len() < 3 {
            let last = *v.plan.last().unwrap_or(&v.lane);
            let succ = &town.lane(last).successors;
            v.plan.push(succ[self.rng.random_range(0..succ.len())]);
        }
    }

    /// Decides every vehicle's acceleration for the coming frame.
    pub fn plan_frame(&mut self, town: &Town, lights: &Lights, obstacles: &Obstacles<'_>) {
        self.fill_occupancy(town, obstacles);
        let mut accels = Vec::with_capacity(self.vehicles.len());
        for (i, v) in self.vehicles.iter().enumerate() {
            let half = v.size.0 / 2.0;
            let mut a = f64::INFINITY;
            // Free-road term, slowed ahead of and through junction turns.
            let v0 = turn_speed(town, v);
            a = a.min(ACCEL * (1.0 - (v.speed / v0.max(0.1)).powi(4)));
            // Leader along the path.
            if let Some((gap, speed)) = self.leader(town, i, v) {
                a += idm(v.speed, gap, speed).min(0.0);
            }
            // Stop line at the junction ahead.
            let lane = town.lane(v.lane);
            let to_line = lane.length() - v.s - half - 0.5;
            if matches!(lane.kind, LaneKind::Road { .. }) && to_line < LOOKAHEAD {
                let next = v.plan[0];
                let stop = self.must_stop(lights, i, v, next, to_line);
                if stop && to_line > -0.5 {
                    a += idm(v.speed, to_line.max(0.05), 0.0).min(0.0);
                } else if !stop && to_line < v.speed * FRAME + 1.0 {
                    // Crossing the line this frame: claim the connector now,
                    // so vehicles planned after us this frame yield.
                    self.entering[next].push(i);
                }
            }
            // Pedestrians on the road ahead of us.
            a = yield_to_pedestrians(town, obstacles.crossing, v, a);
            accels.push(a.max(-9.0));
        }
        for (v, a) in self.vehicles.iter_mut().zip(accels) {
            v.accel = if v.parked { -v.speed / FRAME } else { a };
        }
    }

    /// Rebuilds who is on each lane (the ego included) and who is about to
    /// enter each connector: every vehicle's planning this frame reads
    /// them, so they must describe the frame's start.
    fn fill_occupancy(&mut self, town: &Town, obstacles: &Obstacles<'_>) {
        for occ in &mut self.occupancy {
            occ.clear();
        }
        for e in &mut self.entering {
            e.clear();
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            self.occupancy[v.lane].push((v.s, v.size.0 / 2.0, i));
            // A vehicle just past a lane's end still covers it with its tail.
            if let Some(prev) = v.prev.filter(|_| v.s < v.size.0 / 2.0) {
                self.occupancy[prev].push((town.lane(prev).length() + v.s, v.size.0 / 2.0, i));
            }
            let lane = town.lane(v.lane);
            if matches!(lane.kind, LaneKind::Road { .. })
                && lane.length() - v.s - v.size.0 / 2.0 < 0.0
            {
                self.entering[v.plan[0]].push(i);
            }
        }
        if let Some((lane, s, len)) = obstacles.ego {
            self.occupancy[lane].push((s, len / 2.0, EGO));
        }
    }

    /// The nearest vehicle (or the ego) ahead of vehicle `i` on its path,
    /// as (gap, speed), searching lane by lane until one is found or the
    /// lookahead ends: the one it keeps its distance to.
    fn leader(&self, town: &Town, i: usize, v: &Vehicle) -> Option<(f64, f64)> {
        let half = v.size.0 / 2.0;
        let mut offset = -v.s;
        let mut leader: Option<(f64, f64)> = None;
        for (k, &lane) in std::iter::once(&v.lane).chain(&v.plan).enumerate() {
            for &(s, h, j) in &self.occupancy[lane] {
                if j == i || (k == 0 && s <= v.s) {
                    continue;
                }
                let gap = offset + s - h - half;
                let speed = if j == EGO {
                    0.0
                } else {
                    self.vehicles[j].speed
                };
                if leader.is_none_or(|(g, _)| gap < g) {
                    leader = Some((gap, speed));
                }
            }
            // Vehicles that took another turn from our approach are still
            // in our way while their paths overlap.
            for &sib in &self.siblings[lane] {
                for &(_, h, j) in &self.occupancy[sib] {
                    if j == i || j == EGO {
                        continue;
                    }
                    let pr = town.lane(lane).line.project(self.vehicles[j].pos);
                    if pr.distance < (v.size.1 + self.vehicles[j].size.1) / 2.0 + 0.3
                        && (k > 0 || pr.s > v.s)
                    {
                        let gap = offset + pr.s - h - half;
                        if leader.is_none_or(|(g, _)| gap < g) {
                            leader = Some((gap, self.vehicles[j].speed));
                        }
                    }
                }
            }
            if leader.is_some() {
                break;
            }
            offset += town.lane(lane).length();
            if offset > LOOKAHEAD {
                break;
            }
        }
        leader
    }

    /// Whether vehicle `i`, `to_line` metres before its stop line, must stop
    /// there rather than enter connector `next`: a red light (or a yellow
    /// it can still stop for), a crossing connector in use, or no room on
    /// the exit lane.
    fn must_stop(
        &self,
        lights: &Lights,
        i: usize,
        v: &Vehicle,
        next: LaneId,
        to_line: f64,
    ) -> bool {
        (match lights.approach_state(v.lane) {
            Some(LightState::Red) => true,
            Some(LightState::Yellow) => to_line > v.speed * v.speed / (2.0 * COMFORT_DECEL),
            _ => false,
        }) || self.conflicts[next].iter().any(|&c| {
            self.occupancy[c].iter().any(|o| o.2 != i) || self.entering[c].iter().any(|&o| o != i)
        }) || {
            // Do not block the box: the exit lane needs room for us.
            let exit = v.plan[1];
            self.occupancy[exit]
                .iter()
                .any(|&(s, h, _)| s - h < v.size.0 + MIN_GAP)
        }
    }

    /// Moves every vehicle by `dt` with its planned acceleration.
    pub fn advance(&mut self, town: &Town, dt: f64, time: f64) {
        let mut vehicles = std::mem::take(&mut self.vehicles);
        for v in &mut vehicles {
            v.speed = (v.speed + v.accel * dt).max(0.0);
            v.s += v.speed * dt;
            while v.s > town.lane(v.lane).length() {
                v.s -= town.lane(v.lane).length();
                v.prev = Some(v.lane);
                v.lane = v.plan.remove(0);
                self.extend_plan(town, v);
            }
            if v.speed > 0.1 {
                v.moved_at = time;
            }
            let line = &town.lane(v.lane).line;
            v.pos = line.point_at(v.s);
            v.yaw = yaw_of(line.direction_at(v.s));
        }
        self.vehicles = vehicles;
    }

    /// Puts vehicles stuck for a minute (not at a red light) back at a free
    /// spawn point; `free` says whether a spawn point is clear of everything.
    pub fn unstick(
        &mut self,
        town: &Town,
        lights: &Lights,
        time: f64,
        free: impl Fn(usize, &[Vehicle]) -> bool,
    ) {
        for i in 0..self.vehicles.len() {
            let v = &self.vehicles[i];
            let at_red = lights
                .approach_state(v.lane)
                .is_some_and(|s| s != LightState::Green);
            if time - v.moved_at < STUCK_S || at_red || v.parked {
                continue;
            }
            let n = town.spawn_points().len();
            let start = self.rng.random_range(0..n);
            if let Some(sp) = (0..n)
                .map(|k| (start + k) % n)
                .find(|&sp| free(sp, &self.vehicles))
            {
                let p = &town.spawn_points()[sp];
                let mut v = self.vehicles[i].clone();
                v.lane = p.lane;
                v.s = p.s;
                v.speed = 0.0;
                v.pos = p.pos;
                v.yaw = p.yaw;
                v.plan.clear();
                v.prev = None;
                v.moved_at = time;
                v.respawns += 1;
                self.extend_plan(town, &mut v);
                self.vehicles[i] = v;
            }
        }
    }
}

/// The occupant id of the ego in [`Traffic`]'s occupancy lists: no vehicle
/// index can be this, and the ego is a leader standing still.
const EGO: usize = usize::MAX;

/// The speed vehicle `v` may cruise at: its own, lowered so that it can
/// slow to the lateral-acceleration limit of each junction turn on its
/// path within the lookahead.
fn turn_speed(town: &Town, v: &Vehicle) -> f64 {
    let mut v0 = v.cruise;
    let mut to_end = town.lane(v.lane).length() - v.s;
    for (k, &lane) in std::iter::once(&v.lane).chain(&v.plan).enumerate() {
        if let LaneKind::Connector { movement, .. } = town.lane(lane).kind
            && movement != Movement::Straight
        {
            let radius = if movement == Movement::Right {
                6.0
            } else {
                10.0
            };
            let vt = (TURN_LATERAL * radius).sqrt();
            let d = if k == 0 {
                0.0
            } else {
                to_end - town.lane(lane).length()
            };
            v0 = v0.min((vt * vt + 2.0 * 1.5 * d.max(0.0)).sqrt());
        }
        if k < v.plan.len() {
            to_end += town.lane(v.plan[k]).length();
        }
        if to_end > LOOKAHEAD {
            break;
        }
    }
    v0
}

/// The intelligent driver model's braking term for a vehicle at `speed`
/// behind something `gap` metres ahead moving at `lead_speed`: leaders,
/// stop lines and pedestrians all brake with it.
fn idm(speed: f64, gap: f64, lead_speed: f64) -> f64 {
    let dv = speed - lead_speed;
    let want = MIN_GAP + speed * HEADWAY + speed * dv / (2.0 * (ACCEL * COMFORT_DECEL).sqrt());
    -ACCEL * (want.max(0.0) / gap.max(0.1)).powi(2)
}

/// Adds to acceleration `a` the braking for each pedestrian on vehicle
/// `v`'s lane or next two within 40 m, one after another in the order of
/// `crossing` (the sum's order is part of the result).
fn yield_to_pedestrians(town: &Town, crossing: &[DVec2], v: &Vehicle, mut a: f64) -> f64 {
    let half = v.size.0 / 2.0;
    for p in crossing {
        if p.distance_squared(v.pos) > 45.0 * 45.0 {
            continue;
        }
        let mut offset = -v.s;
        for &l in std::iter::once(&v.lane).chain(v.plan.iter().take(2)) {
            let pr = town.lane(l).line.project(*p);
            let ahead = offset + pr.s;
            if pr.distance < v.size.1 / 2.0 + 1.2 && ahead > 0.0 && ahead < 40.0 {
                a += idm(v.speed, ahead - half - 1.0, 0.0).min(0.0);
                break;
            }
            offset += town.lane(l).length();
        }
    }
    a
}
