//! Seeded placement of buildings, fences, trees and street lamps along the
//! roads of an imported town, from the ranges in its [`Style`].

use glam::DVec2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geom::{OrientedBox, yaw_of};
use crate::town::{Building, Fence, Pole, PoleKind, Scenery, Style, Surface, Town, Tree};

/// Occupancy of the ground on a 1 m grid: road, sidewalk, or taken.
struct Ground {
    origin: DVec2,
    nx: usize,
    ny: usize,
    taken: Vec<bool>,
}

impl Ground {
    fn new(town: &Town) -> Self {
        let (lo, hi) = town.bounds();
        let origin = lo - 40.0;
        let (nx, ny) = ((hi.x - lo.x + 80.0) as usize, (hi.y - lo.y + 80.0) as usize);
        let mut taken = vec![false; nx * ny];
        for y in 0..ny {
            for x in 0..nx {
                let c = origin + DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                // Keep a 1 m margin from the sidewalk.
                taken[y * nx + x] = [DVec2::ZERO, DVec2::X, -DVec2::X, DVec2::Y, -DVec2::Y]
                    .iter()
                    .any(|o| town.surface_at(c + *o) != Surface::Offroad);
            }
        }
        Self {
            origin,
            nx,
            ny,
            taken,
        }
    }

    fn cells(&self, b: &OrientedBox) -> Option<Vec<usize>> {
        let corners = b.corners();
        let lo = corners.iter().fold(DVec2::INFINITY, |a, c| a.min(*c)) - self.origin;
        let hi = corners.iter().fold(DVec2::NEG_INFINITY, |a, c| a.max(*c)) - self.origin;
        if lo.x < 0.0 || lo.y < 0.0 || hi.x >= self.nx as f64 || hi.y >= self.ny as f64 {
            return None;
        }
        let mut out = Vec::new();
        for y in lo.y.floor() as usize..=hi.y.floor() as usize {
            for x in lo.x.floor() as usize..=hi.x.floor() as usize {
                let c = self.origin + DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                let grown = OrientedBox {
                    half_extents: b.half_extents + 0.75,
                    ..*b
                };
                if grown.contains(c) {
                    out.push(y * self.nx + x);
                }
            }
        }
        Some(out)
    }

    /// Claims the box's cells if all are free.
    fn claim(&mut self, b: &OrientedBox) -> bool {
        match self.cells(b) {
            Some(cells) if cells.iter().all(|&c| !self.taken[c]) => {
                cells.iter().for_each(|&c| self.taken[c] = true);
                true
            }
            _ => false,
        }
    }
}

fn range(rng: &mut ChaCha8Rng, (a, b): (f64, f64)) -> f64 {
    if b > a { rng.random_range(a..b) } else { a }
}

/// Places scenery beside every road of `town`.
pub fn generate(town: &Town, style: &Style, seed: u64) -> Scenery {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5ce7_e4e1);
    let mut ground = Ground::new(town);
    let edge = town.lane_width() + town.sidewalk_width();
    let mut sc = Scenery {
        style: style.clone(),
        buildings: vec![],
        trees: vec![],
        poles: vec![],
        fences: vec![],
    };
    for road in town.roads() {
        let line = crate::geom::Polyline::new(road.centre.clone());
        for side in [1.0, -1.0] {
            // Buildings and their front fences, one lot after another.
            let mut s = range(&mut rng, (0.0, 6.0));
            while s < line.length() {
                let frontage = range(&mut rng, style.frontage);
                let depth = range(&mut rng, style.depth);
                let setback = range(&mut rng, style.setback);
                let mid = s + frontage / 2.0;
                let d = line.direction_at(mid);
                let n = d.perp() * side;
                let b = OrientedBox {
                    centre: line.point_at(mid) + n * (edge + setback + depth / 2.0),
                    yaw: yaw_of(d),
                    half_extents: DVec2::new(frontage / 2.0, depth / 2.0),
                };
                if ground.claim(&b) {
                    let storeys =
                        rng.random_range(style.storeys.0..=style.storeys.1.max(style.storeys.0));
                    sc.buildings.push(Building {
                        centre: b.centre,
                        size: DVec2::new(frontage, depth),
                        yaw: b.yaw,
                        height: storeys as f64 * style.storey_height,
                        facade: rng.random_range(0..style.facades.len()) as u8,
                        roof: rng.random_range(0..style.roofs.len()) as u8,
                        windows: rng.random_range(2..=5),
                    });
                    if setback > 2.0 && rng.random_bool(style.fence_share.clamp(0.0, 1.0)) {
                        let base = line.point_at(mid) + n * (edge + 1.0);
                        sc.fences.push(Fence {
                            from: base - d * frontage / 2.0,
                            to: base + d * frontage / 2.0,
                            height: 1.2,
                        });
                    }
                }
                s += frontage + range(&mut rng, style.gap);
            }
            // Street trees just behind the sidewalk, where the ground is free.
            if style.tree_spacing > 0.0 {
                let mut s = range(&mut rng, (0.0, style.tree_spacing));
                while s < line.length() {
                    let d = line.direction_at(s);
                    let pos = line.point_at(s) + d.perp() * side * (edge + 1.5);
                    let b = OrientedBox {
                        centre: pos,
                        yaw: 0.0,
                        half_extents: DVec2::splat(0.5),
                    };
                    if ground.claim(&b) {
                        let height = range(&mut rng, style.tree_height);
                        sc.trees.push(Tree {
                            pos,
                            height,
                            crown: height * range(&mut rng, (0.2, 0.32)),
                            foliage: rng.random_range(0..style.foliage.len()) as u8,
                        });
                    }
                    s += style.tree_spacing * range(&mut rng, (0.7, 1.3));
                }
            }
            // Street lamps on the sidewalk near the curb, clear of junctions.
            if style.pole_spacing > 0.0 {
                let mut s = style.pole_spacing / 2.0;
                while s < line.length() {
                    let d = line.direction_at(s);
                    let pos = line.point_at(s) + d.perp() * side * (town.lane_width() + 0.5);
                    let near_junction = town
                        .junctions()
                        .iter()
                        .any(|j| (pos - j.centre).abs().max_element() < j.half_size + 4.0);
                    if !near_junction && town.surface_at(pos) == Surface::Sidewalk {
                        sc.poles.push(Pole {
                            pos,
                            height: 6.5,
                            kind: PoleKind::Lamp,
                        });
                    }
                    s += style.pole_spacing;
                }
            }
        }
    }
    sc
}
