//! Health of the traffic over a run: collisions between NPC vehicles,
//! gridlock (share of vehicles that moved in each 60 s window) and
//! pedestrians inside buildings. `sim run` prints it; the soak test checks it.

use glam::DVec2;

use super::World;
use crate::geom::OrientedBox;

/// Length of a gridlock window, s.
pub const WINDOW_S: f64 = 60.0;

/// What a [`Monitor`] found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrafficReport {
    /// Simulated seconds.
    pub seconds: f64,
    /// Vehicle-hours driven.
    pub vehicle_hours: f64,
    /// Distinct NPC–NPC contacts (a pair starting to overlap).
    pub npc_collisions: usize,
    /// Lowest share of vehicles that moved at least 1 m in a full 60 s window.
    pub min_moved_share: f64,
    /// Pedestrian-frames spent inside a building footprint.
    pub pedestrians_in_buildings: usize,
    /// Vehicles put back at a spawn point after being stuck.
    pub respawns: u32,
    /// Distance driven by all NPC vehicles, km.
    pub npc_km: f64,
    /// Time and place of each NPC–NPC contact.
    pub collision_sites: Vec<(f64, DVec2)>,
}

/// Watches a world frame by frame.
#[derive(Clone, Debug, Default)]
pub struct Monitor {
    report: TrafficReport,
    touching: Vec<(usize, usize)>,
    window_start: Vec<DVec2>,
    window_t: f64,
    last: Vec<DVec2>,
    moved_share: Option<f64>,
    buildings: Vec<(OrientedBox, f64)>,
}

impl Monitor {
    /// Call after every step.
    pub fn observe(&mut self, world: &World) {
        let m = world.measurements();
        let r = &mut self.report;
        r.seconds = m.time;
        r.vehicle_hours += m.vehicles.len() as f64 * super::FRAME_DT / 3600.0;
        if self.last.len() == m.vehicles.len() {
            r.npc_km += m
                .vehicles
                .iter()
                .zip(&self.last)
                .map(|(v, p)| v.pos.distance(*p).min(5.0))
                .sum::<f64>()
                / 1000.0;
        }
        self.last = m.vehicles.iter().map(|v| v.pos).collect();
        r.respawns = world.traffic().vehicles.iter().map(|v| v.respawns).sum();
        // NPC–NPC overlaps, by a sweep along x.
        let boxes: Vec<OrientedBox> = m.vehicles.iter().map(|v| v.footprint()).collect();
        let mut order: Vec<usize> = (0..boxes.len()).collect();
        order.sort_by(|&a, &b| boxes[a].centre.x.total_cmp(&boxes[b].centre.x));
        let mut now = Vec::new();
        for (k, &a) in order.iter().enumerate() {
            for &b in &order[k + 1..] {
                if boxes[b].centre.x - boxes[a].centre.x > 6.0 {
                    break;
                }
                if boxes[a].overlaps(&boxes[b]) {
                    now.push((a.min(b), a.max(b)));
                }
            }
        }
        for p in now.iter().filter(|p| !self.touching.contains(p)) {
            r.npc_collisions += 1;
            r.collision_sites
                .push((m.time, (boxes[p.0].centre + boxes[p.1].centre) / 2.0));
        }
        self.touching = now;
        // Pedestrians inside buildings.
        if self.buildings.is_empty() {
            self.buildings = world
                .town()
                .scenery()
                .buildings
                .iter()
                .map(|b| {
                    (
                        OrientedBox {
                            centre: b.centre,
                            yaw: b.yaw,
                            half_extents: b.size / 2.0,
                        },
                        (b.size / 2.0).length_squared(),
                    )
                })
                .collect();
        }
        r.pedestrians_in_buildings += m
            .pedestrians
            .iter()
            .filter(|p| {
                self.buildings
                    .iter()
                    .any(|(b, r2)| b.centre.distance_squared(p.pos) <= *r2 && b.contains(p.pos))
            })
            .count();
        // Gridlock windows.
        if self.window_start.len() != m.vehicles.len() {
            self.window_start = m.vehicles.iter().map(|v| v.pos).collect();
            self.window_t = m.time;
        } else if m.time - self.window_t >= WINDOW_S - 1e-9 {
            let moved = m
                .vehicles
                .iter()
                .zip(&self.window_start)
                .filter(|(v, p)| v.pos.distance(**p) >= 1.0)
                .count();
            let share = if m.vehicles.is_empty() {
                1.0
            } else {
                moved as f64 / m.vehicles.len() as f64
            };
            self.moved_share = Some(self.moved_share.map_or(share, |s: f64| s.min(share)));
            self.window_start = m.vehicles.iter().map(|v| v.pos).collect();
            self.window_t = m.time;
        }
        r.min_moved_share = self.moved_share.unwrap_or(1.0);
    }

    /// The report so far.
    pub fn report(&self) -> &TrafficReport {
        &self.report
    }
}
