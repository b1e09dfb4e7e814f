//! Raised curbs where the road meets the sidewalk. The edge is traced on the
//! ground map itself (marching squares over its road texels), so curbs
//! follow exactly what is painted: straight edges, junction fillets, the
//! closed side of a T. Each traced outline is simplified to straight runs
//! (Douglas–Peucker) and every run becomes one long low box.

use std::collections::HashMap;

use glam::DVec2;

use super::boxes::{BoxInstance, PLAIN, class, standing};
use super::ground::{GroundMap, ROAD, SIDEWALK, TEXEL_M};
use crate::town::Rgb;

/// Curb height, m (a standard curb stone).
pub const CURB_HEIGHT_M: f64 = 0.15;
/// Curb width, m.
pub const CURB_WIDTH_M: f64 = 0.25;
/// Largest distance of a traced edge from its simplified run, m.
const TOLERANCE_M: f64 = 0.06;

/// An edge between two texel centres: horizontal `(x, y)`–`(x+1, y)` or
/// vertical `(x, y)`–`(x, y+1)`, where the road boundary crosses it.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
struct Edge {
    x: u32,
    y: u32,
    vertical: bool,
}

/// The road's outlines in world coordinates, each with the road on its left.
pub fn road_outlines(map: &GroundMap) -> Vec<Vec<DVec2>> {
    let (w, h) = (map.width, map.height);
    let road = |x: u32, y: u32| map.surface[(y * w + x) as usize] == ROAD;
    // Each cell between four texel centres contributes segments from an edge
    // where the ring of its corners (clockwise on the map) enters the road
    // to the next edge where it leaves it; diagonal road corners stay apart.
    let mut next: HashMap<Edge, Edge> = HashMap::new();
    for y in 0..h.saturating_sub(1) {
        for x in 0..w.saturating_sub(1) {
            let ring = [
                road(x, y),
                road(x + 1, y),
                road(x + 1, y + 1),
                road(x, y + 1),
            ];
            if ring.iter().all(|&r| r == ring[0]) {
                continue;
            }
            let edges = [
                Edge {
                    x,
                    y,
                    vertical: false,
                },
                Edge {
                    x: x + 1,
                    y,
                    vertical: true,
                },
                Edge {
                    x,
                    y: y + 1,
                    vertical: false,
                },
                Edge {
                    x,
                    y,
                    vertical: true,
                },
            ];
            for i in 0..4 {
                if ring[i] || !ring[(i + 1) % 4] {
                    continue; // not entering the road here
                }
                let leave = (1..4)
                    .map(|k| (i + k) % 4)
                    .find(|&j| ring[j] && !ring[(j + 1) % 4])
                    .expect("a ring that enters the road leaves it");
                next.insert(edges[i], edges[leave]);
            }
        }
    }
    let point = |e: Edge| {
        let (fx, fy) = if e.vertical {
            (e.x as f64, e.y as f64 + 0.5)
        } else {
            (e.x as f64 + 0.5, e.y as f64)
        };
        DVec2::new(
            map.lo.x + (fx + 0.5) * TEXEL_M,
            map.hi.y - (fy + 0.5) * TEXEL_M,
        )
    };
    // Chains: open ones (ending at the map's border) from their first edge,
    // then the closed loops. Starts are sorted so the result is the same
    // every run whatever the hash map's order.
    let ends: std::collections::HashSet<Edge> = next.values().copied().collect();
    let mut starts: Vec<Edge> = next.keys().filter(|e| !ends.contains(e)).copied().collect();
    let key = |e: &Edge| (e.y, e.x, e.vertical);
    starts.sort_by_key(key);
    let mut rest: Vec<Edge> = next.keys().copied().collect();
    rest.sort_by_key(key);
    starts.extend(rest);
    let mut out = Vec::new();
    for s in starts {
        if !next.contains_key(&s) {
            continue;
        }
        let mut chain = vec![point(s)];
        let mut e = s;
        while let Some(n) = next.remove(&e) {
            chain.push(point(n));
            e = n;
        }
        if chain.len() >= 2 {
            out.push(chain);
        }
    }
    out
}

/// The points of `line` kept by Douglas–Peucker within `tol`.
fn simplify(line: &[DVec2], tol: f64) -> Vec<DVec2> {
    fn rec(line: &[DVec2], tol: f64, out: &mut Vec<DVec2>) {
        let (a, b) = (line[0], line[line.len() - 1]);
        let d = b - a;
        let len = d.length();
        let dist = |p: DVec2| {
            if len < 1e-12 {
                p.distance(a)
            } else {
                (p - a).perp_dot(d).abs() / len
            }
        };
        let far = (1..line.len() - 1).max_by(|&i, &j| dist(line[i]).total_cmp(&dist(line[j])));
        match far {
            Some(i) if dist(line[i]) > tol => {
                rec(&line[..=i], tol, out);
                rec(&line[i..], tol, out);
            }
            _ => out.push(b),
        }
    }
    let mut out = vec![line[0]];
    if line.len() > 1 {
        rec(line, tol, &mut out);
    }
    out
}

/// One curb box per straight run of the road's edge that has a sidewalk
/// behind it, in the town's curb colour; class "road line + sidewalk", as
/// CARLA tags curbs with the sidewalk.
pub fn curb_boxes(map: &GroundMap, color: Rgb) -> Vec<BoxInstance> {
    let color = [
        color[0] as f32 / 255.0,
        color[1] as f32 / 255.0,
        color[2] as f32 / 255.0,
    ];
    let mut out = Vec::new();
    for outline in road_outlines(map) {
        for run in simplify(&outline, TOLERANCE_M).windows(2) {
            let (a, b) = (run[0], run[1]);
            let d = b - a;
            let len = d.length();
            if len < 0.05 {
                continue;
            }
            // The road is on the left, so the sidewalk is on the right.
            let right = -d.perp() / len;
            let mid = (a + b) / 2.0;
            let behind = map
                .texel_at(mid + right * (CURB_WIDTH_M + 0.2))
                .map(|i| map.surface[i]);
            if behind != Some(SIDEWALK) {
                continue;
            }
            out.push(standing(
                mid + right * (CURB_WIDTH_M / 2.0),
                0.0,
                d.y.atan2(d.x),
                // A little longer than the run so corners close.
                (len + CURB_WIDTH_M * 0.5, CURB_WIDTH_M, CURB_HEIGHT_M),
                class::ROAD_LINE,
                color,
                PLAIN,
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map with a road band across rows `r0..r1` and sidewalk elsewhere.
    fn band(r0: u32, r1: u32) -> GroundMap {
        let (width, height) = (80u32, 60u32);
        let n = (width * height) as usize;
        let mut surface = vec![SIDEWALK; n];
        for y in r0..r1 {
            for x in 0..width {
                surface[(y * width + x) as usize] = ROAD;
            }
        }
        GroundMap {
            lo: DVec2::ZERO,
            hi: DVec2::new(width as f64 * TEXEL_M, height as f64 * TEXEL_M),
            width,
            height,
            albedo: vec![0; n * 4],
            classes: vec![0; n],
            surface,
        }
    }

    #[test]
    fn a_straight_road_has_two_straight_curbs_on_its_sidewalks() {
        let map = band(20, 40);
        let curbs = curb_boxes(&map, [200, 200, 200]);
        assert_eq!(curbs.len(), 2, "one run per side");
        let road_lo = map.hi.y - 40.0 * TEXEL_M;
        let road_hi = map.hi.y - 20.0 * TEXEL_M;
        for c in &curbs {
            let y = c.centre[1] as f64;
            let below = (y - (road_lo - CURB_WIDTH_M / 2.0)).abs() < 0.01;
            let above = (y - (road_hi + CURB_WIDTH_M / 2.0)).abs() < 0.01;
            assert!(below || above, "curb at y = {y}, road {road_lo}..{road_hi}");
            assert!((2.0 * c.half[0] as f64) > 9.0, "spans the map");
            assert_eq!(c.half[3] as u8, class::ROAD_LINE);
            assert!((2.0 * c.half[2] as f64 - CURB_HEIGHT_M).abs() < 1e-6);
        }
    }

    #[test]
    fn outlines_keep_the_road_on_their_left() {
        let map = band(20, 40);
        for line in road_outlines(&map) {
            let (a, b) = (line[0], line[line.len() - 1]);
            let left = (b - a).perp().normalize();
            let probe = map.texel_at((a + b) / 2.0 + left * 0.5).unwrap();
            assert_eq!(map.surface[probe], ROAD);
        }
    }

    #[test]
    fn simplify_keeps_corners_and_drops_collinear_points() {
        let l: Vec<DVec2> = (0..=10)
            .map(|i| DVec2::new(i as f64, 0.0))
            .chain((1..=10).map(|i| DVec2::new(10.0, i as f64)))
            .collect();
        assert_eq!(
            simplify(&l, 0.01),
            vec![DVec2::ZERO, DVec2::new(10.0, 0.0), DVec2::new(10.0, 10.0)]
        );
    }
}
