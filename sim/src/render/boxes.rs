//! Everything above the ground is drawn as boxes: one unit cube, instanced
//! with a pose, size, colour, material and segmentation class. Buildings,
//! tree trunks and crowns, poles, fences and traffic lights are built once
//! per town; vehicles, pedestrians and lit lamps every frame.

use bytemuck::{Pod, Zeroable};
use glam::{DVec2, DVec3};

use super::Looks;
use crate::geom::dir_of;
use crate::town::{Rgb, Town};
use crate::world::{LightState, Measurements};

/// Segmentation classes (SAM's remap of CARLA's tags).
pub mod class {
    /// Buildings, fences, poles, vegetation, sky.
    pub const OTHER: u8 = 0;
    /// Pedestrians.
    pub const PEDESTRIAN: u8 = 1;
    /// Road lines and sidewalks.
    pub const ROAD_LINE: u8 = 2;
    /// Road surface.
    pub const ROAD: u8 = 3;
    /// Vehicles.
    pub const VEHICLE: u8 = 4;
    /// Traffic signs and lights.
    pub const TRAFFIC_SIGN: u8 = 5;
}

/// Plain surface.
pub const PLAIN: f32 = 0.0;
/// Facade with windows.
pub const WINDOWS: f32 = 1.0;
/// Glowing (a lit lamp).
pub const GLOW: f32 = 2.0;

/// One box as the shader reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct BoxInstance {
    /// Centre (x, y, z) and yaw.
    pub centre: [f32; 4],
    /// Half extents (x, y, z) and class.
    pub half: [f32; 4],
    /// Colour (linear 0..1) and material.
    pub color: [f32; 4],
}

impl BoxInstance {
    /// The box's centre, m.
    pub fn centre(&self) -> DVec3 {
        DVec3::new(
            self.centre[0] as f64,
            self.centre[1] as f64,
            self.centre[2] as f64,
        )
    }

    /// Half extents along its own axes, m.
    pub fn half(&self) -> DVec3 {
        DVec3::new(
            self.half[0] as f64,
            self.half[1] as f64,
            self.half[2] as f64,
        )
    }

    /// A point given in the box's frame (origin at its centre, x along its
    /// yaw), in the world: the shader's `box_corner` on the CPU.
    pub fn to_world(&self, local: DVec3) -> DVec3 {
        let (s, c) = (self.centre[3] as f64).sin_cos();
        self.centre()
            + DVec3::new(
                c * local.x - s * local.y,
                s * local.x + c * local.y,
                local.z,
            )
    }

    /// A horizontal world vector in the box's frame.
    pub fn to_local(&self, v: DVec2) -> DVec2 {
        let (s, c) = (self.centre[3] as f64).sin_cos();
        DVec2::new(c * v.x + s * v.y, -s * v.x + c * v.y)
    }

    /// Its eight corners in the world.
    pub fn corners(&self) -> [DVec3; 8] {
        let h = self.half();
        std::array::from_fn(|k| {
            let sign = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
            self.to_world(DVec3::new(sign(1) * h.x, sign(2) * h.y, sign(4) * h.z))
        })
    }
}

fn rgb(c: Rgb) -> [f32; 3] {
    [
        c[0] as f32 / 255.0,
        c[1] as f32 / 255.0,
        c[2] as f32 / 255.0,
    ]
}

/// A box standing on the ground at `pos`.
pub fn standing(
    pos: DVec2,
    z0: f64,
    yaw: f64,
    size: (f64, f64, f64),
    class: u8,
    color: [f32; 3],
    material: f32,
) -> BoxInstance {
    BoxInstance {
        centre: [
            pos.x as f32,
            pos.y as f32,
            (z0 + size.2 / 2.0) as f32,
            yaw as f32,
        ],
        half: [
            (size.0 / 2.0) as f32,
            (size.1 / 2.0) as f32,
            (size.2 / 2.0) as f32,
            class as f32,
        ],
        color: [color[0], color[1], color[2], material],
    }
}

/// The town's fixed boxes.
pub fn static_boxes(town: &Town) -> Vec<BoxInstance> {
    let sc = town.scenery();
    let st = &sc.style;
    let mut out = Vec::new();
    for b in &sc.buildings {
        out.push(standing(
            b.centre,
            0.0,
            b.yaw,
            (b.size.x, b.size.y, b.height),
            class::OTHER,
            rgb(st.facades[b.facade as usize]),
            WINDOWS,
        ));
        out.push(standing(
            b.centre,
            b.height,
            b.yaw,
            (b.size.x + 0.4, b.size.y + 0.4, 0.5),
            class::OTHER,
            rgb(st.roofs[b.roof as usize]),
            PLAIN,
        ));
    }
    for t in &sc.trees {
        let trunk = (t.height * 0.45).max(1.5);
        out.push(standing(
            t.pos,
            0.0,
            0.0,
            (0.35, 0.35, trunk),
            class::OTHER,
            [0.33, 0.24, 0.16],
            PLAIN,
        ));
        let crown = rgb(st.foliage[t.foliage as usize]);
        let d = 2.0 * t.crown;
        out.push(standing(
            t.pos,
            trunk - 0.3,
            0.0,
            (d, d, t.height - trunk + 0.3),
            class::OTHER,
            crown,
            PLAIN,
        ));
        out.push(standing(
            t.pos,
            trunk + 0.4,
            std::f64::consts::FRAC_PI_4,
            (d * 0.8, d * 0.8, (t.height - trunk) * 0.8),
            class::OTHER,
            crown,
            PLAIN,
        ));
    }
    for p in &sc.poles {
        out.push(standing(
            p.pos,
            0.0,
            0.0,
            (0.18, 0.18, p.height),
            class::OTHER,
            [0.35, 0.36, 0.38],
            PLAIN,
        ));
        out.push(standing(
            p.pos,
            p.height - 0.2,
            0.0,
            (0.6, 0.6, 0.25),
            class::OTHER,
            [0.9, 0.9, 0.8],
            PLAIN,
        ));
    }
    for f in &sc.fences {
        let d = f.to - f.from;
        out.push(standing(
            (f.from + f.to) / 2.0,
            0.0,
            d.y.atan2(d.x),
            (d.length(), 0.08, f.height),
            class::OTHER,
            [0.45, 0.33, 0.2],
            PLAIN,
        ));
    }
    for l in town.lights() {
        out.push(standing(
            l.pos,
            0.0,
            0.0,
            (0.25, 0.25, 3.2),
            class::TRAFFIC_SIGN,
            [0.2, 0.2, 0.2],
            PLAIN,
        ));
        out.push(standing(
            l.pos,
            3.2,
            l.yaw,
            (0.45, 0.45, 1.2),
            class::TRAFFIC_SIGN,
            [0.12, 0.12, 0.1],
            PLAIN,
        ));
    }
    out
}

/// Boxes that move or change: vehicles, pedestrians, the lit lamps, for
/// those `near` keeps (given a ground position and a radius around a point
/// 1 m above it, so culled agents cost no boxes).
pub fn dynamic_boxes(
    town: &Town,
    m: &Measurements,
    looks: &Looks,
    near: impl Fn(DVec2, f64) -> bool,
    out: &mut Vec<BoxInstance>,
) {
    let (paints, clothes, heights) = (&looks.paints, &looks.clothes, &looks.heights);
    for l in town.lights() {
        let Some(state) = m.lights.get(l.id) else {
            continue;
        };
        if !near(l.pos, 3.5) {
            continue;
        }
        let (z, color) = match state {
            LightState::Red => (4.05, [1.0, 0.1, 0.05]),
            LightState::Yellow => (3.8, [1.0, 0.8, 0.0]),
            LightState::Green => (3.55, [0.1, 1.0, 0.3]),
        };
        let at = l.pos + dir_of(l.yaw) * 0.25;
        out.push(standing(
            at,
            z - 0.17,
            l.yaw,
            (0.1, 0.4, 0.34),
            class::TRAFFIC_SIGN,
            color,
            GLOW,
        ));
    }
    for (i, v) in m.vehicles.iter().enumerate() {
        if !near(v.pos, 0.5 * v.size.0.max(v.size.1) + 1.0) {
            continue;
        }
        let paint = rgb(paints.get(i).copied().unwrap_or([180, 180, 180]));
        out.push(standing(
            v.pos,
            0.25,
            v.yaw,
            (v.size.0, v.size.1, 0.8),
            class::VEHICLE,
            paint,
            PLAIN,
        ));
        out.push(standing(
            v.pos - dir_of(v.yaw) * 0.3,
            1.05,
            v.yaw,
            (v.size.0 * 0.5, v.size.1 * 0.9, 0.45),
            class::VEHICLE,
            [0.15, 0.18, 0.22],
            PLAIN,
        ));
        for side in [-1.0, 1.0] {
            for end in [-1.0, 1.0] {
                let w = v.pos
                    + dir_of(v.yaw) * (end * v.size.0 * 0.32)
                    + dir_of(v.yaw).perp() * (side * v.size.1 * 0.42);
                out.push(standing(
                    w,
                    0.0,
                    v.yaw,
                    (0.6, 0.22, 0.6),
                    class::VEHICLE,
                    [0.05, 0.05, 0.05],
                    PLAIN,
                ));
            }
        }
    }
    for (i, p) in m.pedestrians.iter().enumerate() {
        if !near(p.pos, 1.5) {
            continue;
        }
        let h = heights.get(i).copied().unwrap_or(1.75);
        let cloth = rgb(clothes.get(i).copied().unwrap_or([100, 100, 100]));
        out.push(standing(
            p.pos,
            0.0,
            p.yaw,
            (0.3, 0.4, h * 0.5),
            class::PEDESTRIAN,
            [0.2, 0.2, 0.3],
            PLAIN,
        ));
        out.push(standing(
            p.pos,
            h * 0.5,
            p.yaw,
            (0.32, 0.5, h * 0.36),
            class::PEDESTRIAN,
            cloth,
            PLAIN,
        ));
        out.push(standing(
            p.pos,
            h * 0.86,
            p.yaw,
            (0.22, 0.22, h * 0.14),
            class::PEDESTRIAN,
            [0.85, 0.68, 0.55],
            PLAIN,
        ));
    }
}

/// What moves casts a shadow as one box: a vehicle's body and cabin, a
/// pedestrian's whole height.
pub fn shadow_casters(m: &Measurements, heights: &[f64], out: &mut Vec<BoxInstance>) {
    for v in &m.vehicles {
        out.push(standing(
            v.pos,
            0.0,
            v.yaw,
            (v.size.0 * 0.95, v.size.1 * 0.95, 1.4),
            class::VEHICLE,
            [0.0; 3],
            PLAIN,
        ));
    }
    for (i, p) in m.pedestrians.iter().enumerate() {
        let h = heights.get(i).copied().unwrap_or(1.75);
        out.push(standing(
            p.pos,
            0.0,
            p.yaw,
            (0.3, 0.45, h),
            class::PEDESTRIAN,
            [0.0; 3],
            PLAIN,
        ));
    }
}

/// The unit cube: 24 vertices of (corner, normal), four per face, and the
/// 36 indices of its 12 triangles, counter-clockwise seen from outside (so
/// back faces can be culled). Indexed, a face's corners are shaded once for
/// both of its triangles.
pub fn cube() -> (Vec<[f32; 6]>, Vec<u16>) {
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
    ];
    let (mut v, mut idx) = (Vec::new(), Vec::new());
    for (n, a, b) in faces {
        // a × b = n: (a, b) counter-clockwise seen from outside.
        let base = v.len() as u16;
        for (sa, sb) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            v.push([
                n[0] + sa * a[0] + sb * b[0],
                n[1] + sa * a[1] + sb * b[1],
                n[2] + sa * a[2] + sb * b[2],
                n[0],
                n[1],
                n[2],
            ]);
        }
        idx.extend([0, 1, 2, 0, 2, 3].map(|k| base + k));
    }
    // Corners are ±1, so with half extents the box spans ±half.
    (v, idx)
}
