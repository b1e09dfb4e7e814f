//! Shadows of the town's fixed boxes on the ground, baked once per sun
//! direction: every box's outline is projected along the sun onto the
//! ground and filled into a visibility map. A low sunset sun (4° in CARLA's
//! presets) makes them long, so streets across the light lie in the shade
//! of their buildings. Baking costs a few hundred milliseconds per town and
//! sun and nothing per frame, which a software rasteriser could not afford
//! as a shadow-map pass.

use glam::{DVec2, DVec3};

use super::boxes::BoxInstance;
use super::ground::{GroundMap, TEXEL_M};

/// Full sun in [`sunlit`]'s map.
pub const LIT: u8 = 31;

/// Below this elevation (sin of it) the sun casts no shadows: its light is
/// gone anyway, and shadows would be unbounded.
const LOWEST_SUN: f64 = 0.017;

/// Boxes lower than this cast no baked shadow (curbs).
const LOWEST_CASTER_M: f64 = 0.5;

/// The sun's visibility per ground texel, 0 (shadow) ..= [`LIT`], behind
/// `casters` for a sun in direction `sun` (towards the sun, unit).
pub fn sunlit(map: &GroundMap, casters: &[BoxInstance], sun: DVec3) -> Vec<u8> {
    let mut out = vec![LIT; map.width as usize * map.height as usize];
    if sun.z < LOWEST_SUN {
        return out;
    }
    let drift = DVec2::new(sun.x, sun.y) / sun.z;
    let mut outline = Vec::with_capacity(16);
    for b in casters {
        if 2.0 * b.half[2] as f64 <= LOWEST_CASTER_M {
            continue;
        }
        outline.clear();
        let (s, c) = (b.centre[3] as f64).sin_cos();
        for corner in 0..8 {
            let sx = if corner & 1 == 0 { -1.0 } else { 1.0 };
            let sy = if corner & 2 == 0 { -1.0 } else { 1.0 };
            let sz = if corner & 4 == 0 { -1.0 } else { 1.0 };
            let l = DVec3::new(
                sx * b.half[0] as f64,
                sy * b.half[1] as f64,
                sz * b.half[2] as f64,
            );
            let w = DVec3::new(
                b.centre[0] as f64 + c * l.x - s * l.y,
                b.centre[1] as f64 + s * l.x + c * l.y,
                (b.centre[2] as f64 + l.z).max(0.0),
            );
            outline.push(DVec2::new(w.x, w.y) - drift * w.z);
        }
        fill_convex(map, &hull(&mut outline), &mut out);
    }
    out
}

/// The convex hull of `points`, counter-clockwise (Andrew's monotone chain).
fn hull(points: &mut [DVec2]) -> Vec<DVec2> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut h: Vec<DVec2> = Vec::with_capacity(points.len() * 2);
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &p in iter {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], p) <= 0.0 {
                h.pop();
            }
            h.push(p);
        }
        h.pop();
    }
    h
}

/// Sets to 0 every texel whose centre lies inside the convex polygon `poly`.
fn fill_convex(map: &GroundMap, poly: &[DVec2], out: &mut [u8]) {
    if poly.len() < 3 {
        return;
    }
    let (ylo, yhi) = poly
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.y), b.max(p.y))
        });
    // Texel rows run from the top (hi.y) down.
    let row = |y: f64| (map.hi.y - y) / TEXEL_M - 0.5;
    let r0 = row(yhi).ceil().max(0.0) as i64;
    let r1 = row(ylo).floor().min(map.height as f64 - 1.0) as i64;
    for r in r0..=r1 {
        let y = map.hi.y - (r as f64 + 0.5) * TEXEL_M;
        let (mut xlo, mut xhi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, a) in poly.iter().enumerate() {
            let b = poly[(i + 1) % poly.len()];
            if (a.y <= y) != (b.y <= y) {
                let x = a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x);
                xlo = xlo.min(x);
                xhi = xhi.max(x);
            }
        }
        if xlo > xhi {
            continue;
        }
        let col = |x: f64| (x - map.lo.x) / TEXEL_M - 0.5;
        let c0 = col(xlo).ceil().max(0.0) as i64;
        let c1 = col(xhi).floor().min(map.width as f64 - 1.0) as i64;
        if c0 > c1 {
            continue;
        }
        let base = r as usize * map.width as usize;
        out[base + c0 as usize..=base + c1 as usize].fill(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::boxes::{PLAIN, class, standing};

    fn flat_map() -> GroundMap {
        let (width, height) = (400u32, 400u32);
        let n = (width * height) as usize;
        GroundMap {
            lo: DVec2::new(0.0, 0.0),
            hi: DVec2::new(width as f64 * TEXEL_M, height as f64 * TEXEL_M),
            width,
            height,
            albedo: vec![0; n * 4],
            classes: vec![0; n],
            surface: vec![0; n],
        }
    }

    #[test]
    fn a_post_casts_a_shadow_as_long_as_the_sun_is_low() {
        let map = flat_map();
        // A 10 m post at (10, 25); the sun in the west at 45°, then at 11.3°.
        let post = standing(
            DVec2::new(10.0, 25.0),
            0.0,
            0.0,
            (0.5, 0.5, 10.0),
            class::OTHER,
            [0.0; 3],
            PLAIN,
        );
        for elev in [45f64, 11.31] {
            let e = elev.to_radians();
            let len = 10.0 / e.tan();
            let sun = DVec3::new(-e.cos(), 0.0, e.sin());
            let lit = sunlit(&map, &[post], sun);
            let at = |x: f64| lit[map.texel_at(DVec2::new(x, 25.0)).unwrap()];
            assert_eq!(at(10.0), 0, "under the post");
            assert_eq!(at(9.0), LIT, "on the sun's side");
            let end = (10.25 + len).min(49.9);
            assert_eq!(at(end - 0.3), 0, "{elev}°: shadow reaches {end:.1} m");
            if end < 49.0 {
                assert_eq!(at(end + 0.3), LIT, "{elev}°: and stops there");
            }
            assert_eq!(lit[map.texel_at(DVec2::new(15.0, 27.0)).unwrap()], LIT);
        }
        let night = sunlit(&map, &[post], DVec3::new(-1.0, 0.0, 0.0));
        assert!(night.iter().all(|&v| v == LIT), "no sun, no shadows");
    }

    #[test]
    fn hull_of_a_square_with_an_inner_point() {
        let mut pts = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(0.5, 0.5),
            DVec2::new(1.0, 1.0),
            DVec2::new(0.0, 1.0),
        ];
        let h = hull(&mut pts);
        assert_eq!(h.len(), 4);
        assert!(!h.contains(&DVec2::new(0.5, 0.5)));
    }
}
