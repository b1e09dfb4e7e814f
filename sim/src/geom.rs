//! Small 2-D geometry the town is built from: polylines with arc length,
//! circular arcs sampled finely enough that chords stay within millimetres of
//! the true curve, and oriented boxes for vehicle footprints.

use glam::DVec2;

/// Largest angle one chord of a sampled arc may span. At 3° a 12 m radius
/// deviates from its chord by 4 mm, far below anything a query can tell.
pub const ARC_STEP: f64 = 3.0 * std::f64::consts::PI / 180.0;

/// Vector rotated by −90°: the right-hand side of a heading in our
/// right-handed frame (x east, y north), where right-hand traffic drives.
pub fn right_of(v: DVec2) -> DVec2 {
    DVec2::new(v.y, -v.x)
}

/// Heading angle (radians, counter-clockwise from +x) of a direction.
pub fn yaw_of(v: DVec2) -> f64 {
    v.y.atan2(v.x)
}

/// Unit vector of a heading angle.
pub fn dir_of(yaw: f64) -> DVec2 {
    DVec2::new(yaw.cos(), yaw.sin())
}

/// Angle wrapped to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a <= -std::f64::consts::PI {
        a += t;
    } else if a > std::f64::consts::PI {
        a -= t;
    }
    a
}

/// Points of a circular arc around `centre`, from angle `start` sweeping
/// `sweep` radians (positive = counter-clockwise), both ends included.
pub fn sample_arc(centre: DVec2, radius: f64, start: f64, sweep: f64) -> Vec<DVec2> {
    let n = ((sweep.abs() / ARC_STEP).ceil() as usize).max(1);
    (0..=n)
        .map(|i| centre + radius * dir_of(start + sweep * i as f64 / n as f64))
        .collect()
}

/// Closest point of segment `a`–`b` to `p`: the parameter along it in metres
/// (clamped to the segment) and the distance.
pub fn project_on_segment(p: DVec2, a: DVec2, b: DVec2) -> (f64, f64) {
    let ab = b - a;
    let len = ab.length();
    if len == 0.0 {
        return (0.0, p.distance(a));
    }
    let d = ab / len;
    let s = (p - a).dot(d).clamp(0.0, len);
    (s, p.distance(a + d * s))
}

/// Where a point lies relative to a polyline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Distance along the polyline of the closest point, metres.
    pub s: f64,
    /// Distance from the point to the polyline, metres.
    pub distance: f64,
    /// Signed lateral offset: positive left of the travel direction.
    pub lateral: f64,
    /// The closest point itself.
    pub point: DVec2,
}

/// A polyline with its cumulative arc length, for point-at-distance and
/// projection queries on lane centres and routes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polyline {
    points: Vec<DVec2>,
    cum: Vec<f64>,
}

impl Polyline {
    /// Builds the polyline; consecutive duplicate points are dropped so every
    /// segment has a direction.
    pub fn new(points: Vec<DVec2>) -> Self {
        let mut pts: Vec<DVec2> = Vec::with_capacity(points.len());
        for p in points {
            if pts.last().is_none_or(|q: &DVec2| q.distance(p) > 1e-9) {
                pts.push(p);
            }
        }
        let mut cum = Vec::with_capacity(pts.len());
        let mut acc = 0.0;
        for (i, p) in pts.iter().enumerate() {
            if i > 0 {
                acc += p.distance(pts[i - 1]);
            }
            cum.push(acc);
        }
        Self { points: pts, cum }
    }

    /// The vertices.
    pub fn points(&self) -> &[DVec2] {
        &self.points
    }

    /// Total length in metres.
    pub fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// Cumulative length at each vertex.
    pub fn cumulative(&self) -> &[f64] {
        &self.cum
    }

    fn segment_at(&self, s: f64) -> usize {
        let n = self.points.len();
        if n < 2 {
            return 0;
        }
        match self.cum.binary_search_by(|c| c.total_cmp(&s)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        }
    }

    /// Point at distance `s` along the polyline (clamped to its ends).
    pub fn point_at(&self, s: f64) -> DVec2 {
        if self.points.len() < 2 {
            return self.points.first().copied().unwrap_or(DVec2::ZERO);
        }
        let i = self.segment_at(s);
        let (a, b) = (self.points[i], self.points[i + 1]);
        let seg = self.cum[i + 1] - self.cum[i];
        let t = ((s - self.cum[i]) / seg).clamp(0.0, 1.0);
        a.lerp(b, t)
    }

    /// Unit travel direction at distance `s`.
    pub fn direction_at(&self, s: f64) -> DVec2 {
        if self.points.len() < 2 {
            return DVec2::X;
        }
        let i = self.segment_at(s);
        (self.points[i + 1] - self.points[i]).normalize()
    }

    /// Closest point of the polyline to `p`.
    pub fn project(&self, p: DVec2) -> Projection {
        self.project_within(p, f64::NEG_INFINITY, f64::INFINITY)
    }

    /// Closest point to `p` among the segments that overlap `[lo, hi]` along
    /// the polyline: a route that passes near itself (there and back on a
    /// two-lane road) is followed where the car is, not where it is nearest.
    pub fn project_within(&self, p: DVec2, lo: f64, hi: f64) -> Projection {
        let mut best = Projection {
            s: 0.0,
            distance: f64::INFINITY,
            lateral: 0.0,
            point: self.points.first().copied().unwrap_or(DVec2::ZERO),
        };
        for i in 0..self.points.len().saturating_sub(1) {
            if self.cum[i + 1] < lo || self.cum[i] > hi {
                continue;
            }
            let (a, b) = (self.points[i], self.points[i + 1]);
            let (t, d) = project_on_segment(p, a, b);
            if d < best.distance {
                let dir = (b - a).normalize();
                let point = a + dir * t;
                let side = dir.perp_dot(p - a);
                best = Projection {
                    s: self.cum[i] + t,
                    distance: d,
                    lateral: if side < 0.0 { -d } else { d },
                    point,
                };
            }
        }
        best
    }
}

/// A rectangle turned by `yaw` about its centre: a vehicle's footprint or a
/// building lot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedBox {
    /// Centre of the box.
    pub centre: DVec2,
    /// Heading of the box's length axis, radians.
    pub yaw: f64,
    /// Half the length (along the heading) and half the width.
    pub half_extents: DVec2,
}

impl OrientedBox {
    /// The four corners, counter-clockwise from front-right.
    pub fn corners(&self) -> [DVec2; 4] {
        let f = dir_of(self.yaw) * self.half_extents.x;
        let l = dir_of(self.yaw).perp() * self.half_extents.y;
        let c = self.centre;
        [c + f - l, c + f + l, c - f + l, c - f - l]
    }

    /// Centres of a regular grid of cells of side `step` covering the box,
    /// as CARLA samples footprints (every 10 cm over the full extent).
    pub fn samples(&self, step: f64) -> impl Iterator<Item = DVec2> + '_ {
        let nx = ((2.0 * self.half_extents.x / step).round() as usize).max(1);
        let ny = ((2.0 * self.half_extents.y / step).round() as usize).max(1);
        let f = dir_of(self.yaw);
        let l = f.perp();
        let (sx, sy) = (
            2.0 * self.half_extents.x / nx as f64,
            2.0 * self.half_extents.y / ny as f64,
        );
        (0..nx).flat_map(move |i| {
            (0..ny).map(move |j| {
                let u = -self.half_extents.x + (i as f64 + 0.5) * sx;
                let v = -self.half_extents.y + (j as f64 + 0.5) * sy;
                self.centre + f * u + l * v
            })
        })
    }

    /// Whether two boxes overlap (separating-axis test).
    pub fn overlaps(&self, other: &OrientedBox) -> bool {
        let (a, b) = (self.corners(), other.corners());
        let axes = [
            dir_of(self.yaw),
            dir_of(self.yaw).perp(),
            dir_of(other.yaw),
            dir_of(other.yaw).perp(),
        ];
        axes.iter().all(|ax| {
            let span = |pts: &[DVec2; 4]| {
                pts.iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                        (lo.min(p.dot(*ax)), hi.max(p.dot(*ax)))
                    })
            };
            let ((a0, a1), (b0, b1)) = (span(&a), span(&b));
            a0 <= b1 && b0 <= a1
        })
    }

    /// Whether `p` lies inside the box.
    pub fn contains(&self, p: DVec2) -> bool {
        let d = p - self.centre;
        let f = dir_of(self.yaw);
        d.dot(f).abs() <= self.half_extents.x && f.perp_dot(d).abs() <= self.half_extents.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polyline_point_and_projection() {
        let pl = Polyline::new(vec![
            DVec2::ZERO,
            DVec2::new(10.0, 0.0),
            DVec2::new(10.0, 0.0),
            DVec2::new(10.0, 5.0),
        ]);
        assert_eq!(pl.points().len(), 3);
        assert!((pl.length() - 15.0).abs() < 1e-12);
        assert!(pl.point_at(12.0).distance(DVec2::new(10.0, 2.0)) < 1e-12);
        let pr = pl.project(DVec2::new(4.0, -1.0));
        assert!((pr.s - 4.0).abs() < 1e-12);
        assert!((pr.lateral + 1.0).abs() < 1e-12, "right side is negative");
        let pr = pl.project(DVec2::new(9.0, 3.0));
        assert!((pr.s - 13.0).abs() < 1e-12);
        assert!(pr.lateral > 0.0);
    }

    #[test]
    fn arc_samples_lie_on_circle_and_end_exactly() {
        let pts = sample_arc(DVec2::new(1.0, 2.0), 6.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert_eq!(pts.len(), 31);
        for p in &pts {
            assert!((p.distance(DVec2::new(1.0, 2.0)) - 6.0).abs() < 1e-12);
        }
        assert!(pts.last().unwrap().distance(DVec2::new(1.0, 8.0)) < 1e-12);
    }

    #[test]
    fn box_samples_cover_its_area() {
        let b = OrientedBox {
            centre: DVec2::new(3.0, 4.0),
            yaw: 0.7,
            half_extents: DVec2::new(2.25, 1.0),
        };
        let samples: Vec<_> = b.samples(0.1).collect();
        assert_eq!(samples.len(), 45 * 20);
        assert!(samples.iter().all(|p| b.contains(*p)));
        assert!(!b.contains(b.centre + dir_of(0.7) * 2.3));
    }

    #[test]
    fn wrap_angle_range() {
        for a in [-10.0, -3.2, 0.0, 3.2, 7.0, std::f64::consts::PI] {
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            assert!(
                ((w - a) / std::f64::consts::TAU).fract().abs() < 1e-9
                    || ((w - a) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
