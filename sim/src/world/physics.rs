//! The Rapier side of the world. Everything stands on the ground plane: the
//! ego is a dynamic body free to move in x, y and to turn about z; NPC
//! vehicles and pedestrians are kinematic bodies moved along their paths;
//! buildings, posts, poles, fences and tree trunks are fixed colliders (the
//! "other" collision class). Only the ego's contacts are solved, which is
//! all a benchmark measures, and they give the collision impulses.

use glam::DVec2;
use rapier3d::prelude::*;

use super::pedestrian::{Pedestrian, RADIUS};
use super::traffic::Vehicle;
use crate::town::Town;

/// What the ego touched.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Hit {
    /// An NPC vehicle (its index).
    Vehicle(usize),
    /// A pedestrian (its index).
    Pedestrian(usize),
    /// Anything static: buildings, posts, poles, fences, trees.
    Other,
}

/// Agents farther than this from the ego are left out of the physics, m.
/// A frame moves nothing more than a few metres, so this is far beyond reach.
const ACTIVE_RADIUS: f64 = 40.0;

const OTHER: u128 = 0;
const VEHICLE: u128 = 1 << 64;
const PEDESTRIAN: u128 = 2 << 64;

fn v3(p: DVec2, z: f64) -> Vector {
    Vector::new(p.x as f32, p.y as f32, z as f32)
}

fn pose(p: DVec2, z: f64, yaw: f64) -> Pose {
    Pose::new(v3(p, z), Vector::new(0.0, 0.0, yaw as f32))
}

/// The physics state.
pub struct Physics {
    world: PhysicsWorld,
    ego: Option<(RigidBodyHandle, ColliderHandle)>,
    vehicles: Vec<RigidBodyHandle>,
    pedestrians: Vec<RigidBodyHandle>,
}

impl Physics {
    /// Builds the static scene and one body per agent; `dt` is the sub-step.
    pub fn new(town: &Town, vehicles: &[Vehicle], pedestrians: &[Pedestrian], dt: f64) -> Self {
        let mut world = PhysicsWorld {
            gravity: Vector::ZERO,
            ..PhysicsWorld::default()
        };
        world.integration_parameters.dt = dt as f32;
        let fixed = |world: &mut PhysicsWorld, c: ColliderBuilder| {
            world.insert_collider(c.user_data(OTHER).friction(0.3), None);
        };
        let sc = town.scenery();
        for b in &sc.buildings {
            let c = ColliderBuilder::cuboid(
                (b.size.x / 2.0) as f32,
                (b.size.y / 2.0) as f32,
                (b.height / 2.0) as f32,
            )
            .position(pose(b.centre, b.height / 2.0, b.yaw));
            fixed(&mut world, c);
        }
        for p in &sc.poles {
            fixed(
                &mut world,
                ColliderBuilder::cuboid(0.12, 0.12, (p.height / 2.0) as f32).position(pose(
                    p.pos,
                    p.height / 2.0,
                    0.0,
                )),
            );
        }
        for t in &sc.trees {
            fixed(
                &mut world,
                ColliderBuilder::cuboid(0.25, 0.25, 1.5).position(pose(t.pos, 1.5, 0.0)),
            );
        }
        for l in town.lights() {
            fixed(
                &mut world,
                ColliderBuilder::cuboid(0.15, 0.15, 2.5).position(pose(l.pos, 2.5, 0.0)),
            );
        }
        for f in &sc.fences {
            let d = f.to - f.from;
            let c =
                ColliderBuilder::cuboid((d.length() / 2.0) as f32, 0.05, (f.height / 2.0) as f32)
                    .position(pose((f.from + f.to) / 2.0, f.height / 2.0, d.y.atan2(d.x)));
            fixed(&mut world, c);
        }
        let mut ph = Self {
            world,
            ego: None,
            vehicles: Vec::new(),
            pedestrians: Vec::new(),
        };
        vehicles.iter().for_each(|v| ph.add_vehicle(v));
        pedestrians.iter().for_each(|p| ph.add_pedestrian(p));
        ph
    }

    /// Adds a body for the next NPC vehicle (switched off until near the ego).
    pub fn add_vehicle(&mut self, v: &Vehicle) {
        let i = self.vehicles.len();
        let body = RigidBodyBuilder::kinematic_position_based()
            .pose(pose(v.pos, v.size.2 / 2.0, v.yaw))
            .enabled(false);
        let col = ColliderBuilder::cuboid(
            (v.size.0 / 2.0) as f32,
            (v.size.1 / 2.0) as f32,
            (v.size.2 / 2.0) as f32,
        )
        .user_data(VEHICLE | i as u128);
        let (h, _) = self.world.insert(body, col);
        self.vehicles.push(h);
    }

    /// Adds a body for the next pedestrian (switched off until near the ego).
    pub fn add_pedestrian(&mut self, p: &Pedestrian) {
        let i = self.pedestrians.len();
        let body = RigidBodyBuilder::kinematic_position_based()
            .pose(pose(p.pos, p.height / 2.0, p.yaw))
            .enabled(false);
        let col = ColliderBuilder::capsule_z((p.height / 2.0 - RADIUS) as f32, RADIUS as f32)
            .user_data(PEDESTRIAN | i as u128);
        let (h, _) = self.world.insert(body, col);
        self.pedestrians.push(h);
    }

    /// Puts the ego at `pos` facing `yaw`, moving at `speed`.
    pub fn teleport_ego(&mut self, pos: DVec2, yaw: f64, speed: f64) {
        if let Some((h, _)) = self.ego {
            let b = &mut self.world.bodies[h];
            let z = b.translation().z as f64;
            b.set_position(pose(pos, z, yaw), true);
            let fwd = crate::geom::dir_of(yaw) * speed;
            b.set_linvel(Vector::new(fwd.x as f32, fwd.y as f32, 0.0), true);
            b.set_angvel(Vector::ZERO, true);
        }
    }

    /// Adds the ego car: a box of `size` (length, width, height) and `mass`.
    pub fn add_ego(&mut self, pos: DVec2, yaw: f64, size: (f64, f64, f64), mass: f64) {
        let body = RigidBodyBuilder::dynamic()
            .pose(pose(pos, size.2 / 2.0, yaw))
            .enabled_translations(true, true, false)
            .enabled_rotations(false, false, true)
            .ccd_enabled(true);
        let volume = size.0 * size.1 * size.2;
        let col = ColliderBuilder::cuboid(
            (size.0 / 2.0) as f32,
            (size.1 / 2.0) as f32,
            (size.2 / 2.0) as f32,
        )
        .density((mass / volume) as f32)
        .friction(0.3)
        .restitution(0.0);
        self.ego = Some(self.world.insert(body, col));
    }

    /// Moves the kinematic agents to their poses at the end of the coming
    /// sub-step. Only agents near the ego take part in the physics (nothing
    /// else can touch it within a frame); the others are switched off, which
    /// keeps the broad phase small.
    pub fn set_agents(&mut self, vehicles: &[Vehicle], pedestrians: &[Pedestrian]) {
        let ego = self.ego_state().map(|e| e.0);
        let near =
            |p: DVec2| ego.is_some_and(|e| e.distance_squared(p) < ACTIVE_RADIUS * ACTIVE_RADIUS);
        let bodies = &mut self.world.bodies;
        let mut place = |h: RigidBodyHandle, at: Pose, on: bool| {
            let b = &mut bodies[h];
            match (on, b.is_enabled()) {
                (true, true) => b.set_next_kinematic_position(at),
                (true, false) => {
                    b.set_position(at, true);
                    b.set_enabled(true);
                }
                (false, true) => b.set_enabled(false),
                (false, false) => {}
            }
        };
        for (h, v) in self.vehicles.iter().zip(vehicles) {
            place(*h, pose(v.pos, v.size.2 / 2.0, v.yaw), near(v.pos));
        }
        for (h, p) in self.pedestrians.iter().zip(pedestrians) {
            place(*h, pose(p.pos, p.height / 2.0, p.yaw), near(p.pos));
        }
    }

    /// Drives the ego with forward speed `speed` along its heading and yaw
    /// rate `yaw_rate`, steps the physics, and returns what the ego touched
    /// with the impulse of each contact (N·s).
    pub fn step(&mut self, speed: f64, yaw_rate: f64) -> Vec<(Hit, f64)> {
        if let Some((h, _)) = self.ego {
            let b = &mut self.world.bodies[h];
            let fwd = *b.rotation() * Vector::X;
            b.set_linvel(
                Vector::new(fwd.x, fwd.y, 0.0).normalize_or_zero() * speed as f32,
                true,
            );
            b.set_angvel(Vector::new(0.0, 0.0, yaw_rate as f32), true);
        }
        let mut hits = Vec::new();
        if self.ego.is_none() {
            // Without an ego nothing dynamic exists: there is nothing to solve.
            return hits;
        }
        self.world.step();
        if let Some((_, c)) = self.ego {
            for pair in self.world.narrow_phase.contact_pairs_with(c) {
                if !pair.has_any_active_contact() {
                    continue;
                }
                let other = if pair.collider1 == c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                let data = self.world.colliders[other].user_data;
                let index = (data & u64::MAX as u128) as usize;
                let hit = match data >> 64 {
                    1 => Hit::Vehicle(index),
                    2 => Hit::Pedestrian(index),
                    _ => Hit::Other,
                };
                hits.push((hit, pair.total_impulse_magnitude() as f64));
            }
        }
        hits
    }

    /// The ego's pose and velocity after the last step: (position, yaw, velocity).
    pub fn ego_state(&self) -> Option<(DVec2, f64, DVec2)> {
        let (h, _) = self.ego?;
        let b = &self.world.bodies[h];
        let t = b.translation();
        let fwd = *b.rotation() * Vector::X;
        let v = b.linvel();
        Some((
            DVec2::new(t.x as f64, t.y as f64),
            (fwd.y as f64).atan2(fwd.x as f64),
            DVec2::new(v.x as f64, v.y as f64),
        ))
    }
}
