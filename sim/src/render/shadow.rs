//! Shadows of the town's fixed boxes on the ground, baked once per sun
//! direction: every box's outline is projected along the sun onto the
//! ground and filled into a visibility map. A low sunset sun (4° in CARLA's
//! presets) makes them long, so streets across the light lie in the shade
//! of their buildings. Baking costs a few hundred milliseconds per town and
//! sun and nothing per frame, which a software rasteriser could not afford
//! as a shadow-map pass.
//!
//! Two maps come out of it: the ground's own visibility at the ground
//! map's 12.5 cm (crisp shadows on the road), and a coarse map of how high
//! the shade reaches above each half-metre cell, which the box shader reads
//! per vertex so facades and cars are shaded up to the right height.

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
    let grid = Grid::of(map);
    let mut out = vec![LIT; grid.width * grid.height];
    for_each_shaded(&grid, casters, sun, |i, _| out[i] = 0);
    out
}

/// Metres per cell of [`ShadeHeights`].
pub const SHADE_CELL_M: f64 = 0.5;
/// Metres per unit of a [`ShadeHeights`] value.
pub const SHADE_UNIT_M: f64 = 0.25;

/// How high the fixed boxes' shade reaches above each cell: a point above
/// the cell sees the sun when it is higher than this.
pub struct ShadeHeights {
    /// World position of the map's west edge (x) and north edge (y).
    pub west: f64,
    /// See `west`.
    pub north: f64,
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Shade height per cell in [`SHADE_UNIT_M`], rows from the north.
    pub units: Vec<u8>,
}

impl ShadeHeights {
    /// The shade height above world point `p`, m (0 off the map).
    pub fn at(&self, p: DVec2) -> f64 {
        let x = ((p.x - self.west) / SHADE_CELL_M).floor();
        let y = ((self.north - p.y) / SHADE_CELL_M).floor();
        if x < 0.0 || y < 0.0 || x >= self.width as f64 || y >= self.height as f64 {
            return 0.0;
        }
        self.units[y as usize * self.width + x as usize] as f64 * SHADE_UNIT_M
    }
}

/// The shade heights over `map`'s area behind `casters` for `sun`: the
/// top of each caster, lowered by the sun's rise over the distance from
/// the cell to where the ray towards the sun enters the caster.
pub fn shade_heights(map: &GroundMap, casters: &[BoxInstance], sun: DVec3) -> ShadeHeights {
    let grid = Grid {
        west: map.lo.x,
        north: map.hi.y,
        cell: SHADE_CELL_M,
        width: ((map.hi.x - map.lo.x) / SHADE_CELL_M).ceil() as usize,
        height: ((map.hi.y - map.lo.y) / SHADE_CELL_M).ceil() as usize,
    };
    let mut units = vec![0u8; grid.width * grid.height];
    let flat = DVec2::new(sun.x, sun.y);
    let rise = sun.z / flat.length().max(1e-9);
    let toward = flat.normalize_or_zero();
    for_each_shaded(&grid, casters, sun, |i, (b, p)| {
        let Some(d) = entry_distance(b, p, toward) else {
            return;
        };
        let top = b.centre[2] as f64 + b.half[2] as f64;
        let h = ((top - d * rise) / SHADE_UNIT_M).round().clamp(0.0, 255.0) as u8;
        units[i] = units[i].max(h);
    });
    ShadeHeights {
        west: grid.west,
        north: grid.north,
        width: grid.width,
        height: grid.height,
        units,
    }
}

/// Where a ray from `p` along `dir` (horizontal, unit) enters the box's
/// footprint: the distance, 0 inside it, `None` if it misses.
fn entry_distance(b: &BoxInstance, p: DVec2, dir: DVec2) -> Option<f64> {
    let (lp, ld) = (b.to_local(p - b.centre().truncate()), b.to_local(dir));
    let half = b.half().truncate();
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for (o, d, h) in [(lp.x, ld.x, half.x), (lp.y, ld.y, half.y)] {
        if d.abs() < 1e-12 {
            if o.abs() > h {
                return None;
            }
            continue;
        }
        let (ta, tb) = ((-h - o) / d, (h - o) / d);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    (t0 <= t1).then_some(t0)
}

/// A regular grid over the ground, rows from the north.
struct Grid {
    west: f64,
    north: f64,
    cell: f64,
    width: usize,
    height: usize,
}

impl Grid {
    fn of(map: &GroundMap) -> Self {
        Self {
            west: map.lo.x,
            north: map.hi.y,
            cell: TEXEL_M,
            width: map.width as usize,
            height: map.height as usize,
        }
    }
}

/// Calls `f(cell index, (caster, cell centre))` for every cell whose
/// centre lies in a caster's shadow on the ground.
fn for_each_shaded(
    grid: &Grid,
    casters: &[BoxInstance],
    sun: DVec3,
    mut f: impl FnMut(usize, (&BoxInstance, DVec2)),
) {
    if sun.z < LOWEST_SUN {
        return;
    }
    let drift = DVec2::new(sun.x, sun.y) / sun.z;
    let mut outline = Vec::with_capacity(16);
    for b in casters {
        if 2.0 * b.half[2] as f64 <= LOWEST_CASTER_M {
            continue;
        }
        outline.clear();
        outline.extend(
            b.corners()
                .map(|w| DVec2::new(w.x, w.y) - drift * w.z.max(0.0)),
        );
        fill_convex(grid, &hull(&mut outline), |i, p| f(i, (b, p)));
    }
}

/// Whether the shadow `b` casts on the ground (from its base to where its
/// top's falls) reaches anywhere the sun still does, by `sunlit` (0 in a
/// fixed box's shade): sampled every 0.5 m along the lines its centre and
/// its four bottom corners cast. A moving caster whose shadow falls wholly
/// into a building's (at sunset, many) need not be drawn.
pub fn reaches_sun(b: &BoxInstance, sun: DVec3, sunlit: impl Fn(DVec2) -> f32) -> bool {
    let h = b.half();
    let tip = DVec2::new(sun.x, sun.y) / sun.z * (2.0 * h.z);
    let steps = (tip.length() / 0.5).ceil().max(1.0) as usize;
    [
        (0.0, 0.0),
        (h.x, h.y),
        (h.x, -h.y),
        (-h.x, h.y),
        (-h.x, -h.y),
    ]
    .into_iter()
    .map(|(x, y)| b.to_world(DVec3::new(x, y, 0.0)).truncate())
    .any(|from| (0..=steps).any(|k| sunlit(from - tip * (k as f64 / steps as f64)) > 0.0))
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

/// Calls `f(index, centre)` for every grid cell whose centre lies inside
/// the convex polygon `poly`.
fn fill_convex(grid: &Grid, poly: &[DVec2], mut f: impl FnMut(usize, DVec2)) {
    if poly.len() < 3 {
        return;
    }
    let (ylo, yhi) = poly
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.y), b.max(p.y))
        });
    let row = |y: f64| (grid.north - y) / grid.cell - 0.5;
    let r0 = row(yhi).ceil().max(0.0) as i64;
    let r1 = row(ylo).floor().min(grid.height as f64 - 1.0) as i64;
    for r in r0..=r1 {
        let y = grid.north - (r as f64 + 0.5) * grid.cell;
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
        let col = |x: f64| (x - grid.west) / grid.cell - 0.5;
        let c0 = col(xlo).ceil().max(0.0) as i64;
        let c1 = col(xhi).floor().min(grid.width as f64 - 1.0) as i64;
        let base = r as usize * grid.width;
        for c in c0..=c1 {
            let x = grid.west + (c as f64 + 0.5) * grid.cell;
            f(base + c as usize, DVec2::new(x, y));
        }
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

    /// A box standing at (10, 25) with this footprint and height.
    fn block_at_10_25(size: (f64, f64, f64)) -> BoxInstance {
        let at = DVec2::new(10.0, 25.0);
        standing(at, 0.0, 0.0, size, class::OTHER, [0.0; 3], PLAIN)
    }

    /// The sun in the west at `elev` degrees.
    fn western_sun(elev: f64) -> DVec3 {
        let e = elev.to_radians();
        DVec3::new(-e.cos(), 0.0, e.sin())
    }

    #[test]
    fn a_post_casts_a_shadow_as_long_as_the_sun_is_low() {
        let map = flat_map();
        // A 10 m post; the sun at 45°, then at 11.3°.
        let post = block_at_10_25((0.5, 0.5, 10.0));
        for elev in [45f64, 11.31] {
            let len = 10.0 / elev.to_radians().tan();
            let sun = western_sun(elev);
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
    fn shade_reaches_the_caster_top_less_the_suns_rise() {
        let map = flat_map();
        // A 10 m block 2 m wide at x 9..11; the sun in the west at 45°.
        let block = block_at_10_25((2.0, 8.0, 10.0));
        let sun = western_sun(45.0);
        let h = shade_heights(&map, &[block], sun);
        // 4 m east of the block's east face the ray to the sun climbs 4 m
        // before it meets the block: shade up to 6 m.
        let at = |x: f64| h.at(DVec2::new(x, 25.0));
        assert!((at(15.1) - 6.0).abs() <= 0.5, "{}", at(15.1));
        assert!((at(12.1) - 9.0).abs() <= 0.5, "{}", at(12.1));
        assert!(at(10.0) >= 9.5, "on top of the block: its own height");
        assert_eq!(at(8.0), 0.0, "the sunny side");
        assert_eq!(at(22.0), 0.0, "beyond the shadow");
        assert_eq!(h.at(DVec2::new(15.0, 35.0)), 0.0, "beside it");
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
