//! The ground as a texture: the town's surface map (road, junctions,
//! sidewalks, lane markings, lots) rasterised once per town with the same
//! point query the simulator uses, one colour texel and one class texel
//! every 12.5 cm. The ground is then a single textured quad, so road
//! detail costs no triangles.

use glam::DVec2;

use super::boxes::class;
use crate::geom::Polyline;
use crate::town::{Rgb, Surface, Town};

/// Metres per texel.
pub const TEXEL_M: f64 = 0.125;

/// The rasterised ground.
pub struct GroundMap {
    /// World position of the texture's lower-left corner.
    pub lo: DVec2,
    /// World position of the upper-right corner.
    pub hi: DVec2,
    /// Size in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// RGBA colour, rows from the top (north) down.
    pub albedo: Vec<u8>,
    /// Segmentation class per texel.
    pub classes: Vec<u8>,
    /// What lies under each texel before the markings are painted
    /// ([`OFFROAD`], [`SIDEWALK`] or [`ROAD`]): where curbs go.
    pub surface: Vec<u8>,
}

/// [`GroundMap::surface`]: neither road nor sidewalk.
pub const OFFROAD: u8 = 0;
/// [`GroundMap::surface`]: sidewalk.
pub const SIDEWALK: u8 = 1;
/// [`GroundMap::surface`]: road (lanes and junctions).
pub const ROAD: u8 = 2;

fn hash(x: u32, y: u32) -> f32 {
    let mut h = x.wrapping_mul(0x9E37_79B1) ^ y.wrapping_mul(0x85EB_CA77);
    h ^= h >> 15;
    h = h.wrapping_mul(0xC2B2_AE3D);
    h ^= h >> 13;
    (h & 0xFFFF) as f32 / 65535.0
}

fn shade(c: Rgb, k: f32) -> [u8; 4] {
    let f = |v: u8| (v as f32 * k).clamp(0.0, 255.0) as u8;
    [f(c[0]), f(c[1]), f(c[2]), 255]
}

impl GroundMap {
    /// Rasterises `town`.
    pub fn new(town: &Town) -> Self {
        let (lo, hi) = town.bounds();
        let (width, height) = (
            ((hi.x - lo.x) / TEXEL_M).ceil() as u32,
            ((hi.y - lo.y) / TEXEL_M).ceil() as u32,
        );
        let style = &town.scenery().style;
        let n = (width * height) as usize;
        let mut albedo = vec![0u8; n * 4];
        let mut classes = vec![0u8; n];
        let mut surface = vec![OFFROAD; n];
        let texel_pos = |x: u32, y: u32| {
            DVec2::new(
                lo.x + (x as f64 + 0.5) * TEXEL_M,
                hi.y - (y as f64 + 0.5) * TEXEL_M,
            )
        };
        for y in 0..height {
            for x in 0..width {
                let p = texel_pos(x, y);
                let grain = 0.92 + 0.16 * hash(x / 2, y / 2);
                let here = town.surface_at(p);
                let i = (y * width + x) as usize;
                surface[i] = match here {
                    Surface::Lane { .. } | Surface::Junction(_) => ROAD,
                    Surface::Sidewalk => SIDEWALK,
                    Surface::Offroad => OFFROAD,
                };
                let (c, k) = match here {
                    Surface::Lane { .. } => (shade(style.asphalt, grain), class::ROAD),
                    Surface::Junction(_) => (shade(style.asphalt, grain * 1.04), class::ROAD),
                    Surface::Sidewalk => {
                        // Paving slabs with joints every metre.
                        let joint =
                            (p.x.rem_euclid(1.0) < 0.06 || p.y.rem_euclid(1.0) < 0.06) as u8 as f32;
                        (
                            shade(style.sidewalk, grain * (1.0 - 0.12 * joint)),
                            class::ROAD_LINE,
                        )
                    }
                    Surface::Offroad => {
                        let patch = hash(x / 24, y / 24);
                        let base = if patch > 0.5 {
                            style.grass
                        } else {
                            style.ground
                        };
                        (shade(base, grain), class::OTHER)
                    }
                };
                albedo[i * 4..i * 4 + 4].copy_from_slice(&c);
                classes[i] = k;
            }
        }
        let mut map = Self {
            lo,
            hi: DVec2::new(lo.x + width as f64 * TEXEL_M, hi.y),
            width,
            height,
            albedo,
            classes,
            surface,
        };
        map.paint_markings(town);
        map
    }

    /// World position of texel (`x`, `y`)'s centre.
    pub fn texel_centre(&self, x: u32, y: u32) -> DVec2 {
        DVec2::new(
            self.lo.x + (x as f64 + 0.5) * TEXEL_M,
            self.hi.y - (y as f64 + 0.5) * TEXEL_M,
        )
    }

    /// The texel under world point `p`, if it is on the map.
    pub fn texel_at(&self, p: DVec2) -> Option<usize> {
        let x = ((p.x - self.lo.x) / TEXEL_M).floor();
        let y = ((self.hi.y - p.y) / TEXEL_M).floor();
        (x >= 0.0 && y >= 0.0 && x < self.width as f64 && y < self.height as f64)
            .then(|| y as usize * self.width as usize + x as usize)
    }

    /// The texture the shader reads: albedo in RGB, and in A the class
    /// (bits 0..2) with the sun's visibility 0..=31 (bits 3..7), so the
    /// ground costs one texel fetch per pixel.
    pub fn texels(&self, sunlit: &[u8]) -> Vec<u8> {
        let mut out = self.albedo.clone();
        for (i, px) in out.chunks_exact_mut(4).enumerate() {
            px[3] = self.classes[i] | (sunlit[i].min(31) << 3);
        }
        out
    }

    fn paint(&mut self, p: DVec2, color: Rgb) {
        let Some(i) = self.texel_at(p) else {
            return;
        };
        self.albedo[i * 4..i * 4 + 4].copy_from_slice(&[color[0], color[1], color[2], 255]);
        self.classes[i] = class::ROAD_LINE;
    }

    /// Dashed centre lines and solid edge lines, outside junctions.
    fn paint_markings(&mut self, town: &Town) {
        let marking = town.scenery().style.marking;
        let edge = town.lane_width() - 0.25;
        for road in town.roads() {
            let line = Polyline::new(road.centre.clone());
            let mut s = 0.0;
            while s < line.length() {
                let c = line.point_at(s);
                let n = line.direction_at(s).perp();
                let in_junction = town
                    .junctions()
                    .iter()
                    .any(|j| (c - j.centre).abs().max_element() < j.half_size + 0.5);
                if !in_junction {
                    for w in [-0.07, 0.0, 0.07] {
                        if s.rem_euclid(6.0) < 3.0 {
                            self.paint(c + n * w, marking);
                        }
                        for side in [-1.0, 1.0] {
                            self.paint(c + n * (side * edge + w), marking);
                        }
                    }
                }
                s += TEXEL_M * 0.5;
            }
        }
    }
}
