//! Point and footprint queries: which surface a point is on, which lane and
//! which way it drives, and the fractions of a vehicle footprint that are
//! off road or on the opposite lane, as CARLA 0.8.4's server defines them.

use glam::DVec2;

use super::{LaneId, Town};
use crate::geom::{OrientedBox, Projection, dir_of};

/// What lies under a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Surface {
    /// On a road lane outside junctions.
    Lane {
        /// The lane.
        lane: LaneId,
        /// Its driving direction here (unit).
        dir: DVec2,
    },
    /// On the road inside a junction area, where lanes have no direction.
    Junction(super::JunctionId),
    /// On a sidewalk (off road, for CARLA's metric).
    Sidewalk,
    /// Anywhere else: lots, grass, outside the town.
    Offroad,
}

impl Surface {
    /// Whether a car may legally be here: a lane or a junction.
    pub fn is_road(&self) -> bool {
        matches!(self, Surface::Lane { .. } | Surface::Junction(_))
    }
}

/// A point's lane and where it projects onto the lane centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneHit {
    /// The lane.
    pub lane: LaneId,
    /// Driving direction at the point.
    pub dir: DVec2,
    /// Projection onto the lane centre (distance along it, lateral offset).
    pub projection: Projection,
}

/// Shares of a footprint, each in [0, 1].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Fractions {
    /// Share not on road (sidewalks and everything else).
    pub offroad: f64,
    /// Share on road whose lane drives against the vehicle's heading.
    pub otherlane: f64,
}

/// CARLA samples footprints every 10 cm (`ChecksPerCentimeter = 0.1`).
pub const FOOTPRINT_STEP: f64 = 0.1;

impl Town {
    /// The surface under `p`.
    pub fn surface_at(&self, p: DVec2) -> Surface {
        let half = self.data.lane_width;
        let reach = half + self.data.sidewalk_width;
        let mut best = f64::INFINITY;
        let mut hit = None;
        for seg in self.grid.segments_near(p) {
            let r = p - seg.a;
            let t = r.dot(seg.dir).clamp(0.0, seg.len);
            let d2 = (r - seg.dir * t).length_squared();
            if d2 < best {
                best = d2;
                hit = Some((seg.road, seg.dir, seg.dir.perp_dot(r)));
            }
        }
        let on_road = best <= half * half;
        for &j in self.grid.junctions_near(p) {
            let jn = &self.data.junctions[j as usize];
            let d = p - jn.centre;
            if d.x.abs() > jn.half_size || d.y.abs() > jn.half_size {
                continue;
            }
            if on_road {
                return Surface::Junction(j as usize);
            }
            let curb = self.data.curb_radius;
            for f in &self.fillets[j as usize] {
                let (u, v) = ((p - f.origin).dot(f.a), (p - f.origin).dot(f.b));
                let inside = |x: f64| (half..=half + curb).contains(&x);
                if inside(u) && inside(v) {
                    let r = p.distance(f.centre);
                    return if r > curb {
                        Surface::Junction(j as usize)
                    } else if r >= curb - self.data.sidewalk_width {
                        Surface::Sidewalk
                    } else {
                        Surface::Offroad
                    };
                }
            }
        }
        match hit {
            Some((road, dir, side)) if on_road => {
                let road = &self.data.roads[road as usize];
                if side < 0.0 {
                    Surface::Lane {
                        lane: road.forward,
                        dir,
                    }
                } else {
                    Surface::Lane {
                        lane: road.backward,
                        dir: -dir,
                    }
                }
            }
            _ if best <= reach * reach => Surface::Sidewalk,
            _ => Surface::Offroad,
        }
    }

    /// The road lane under `p` (none in junctions and off road), with the
    /// projection of `p` onto its centre line.
    pub fn lane_at(&self, p: DVec2) -> Option<LaneHit> {
        match self.surface_at(p) {
            Surface::Lane { lane, dir } => Some(LaneHit {
                lane,
                dir,
                projection: self.lane(lane).line.project(p),
            }),
            _ => None,
        }
    }

    /// Off-road and opposite-lane shares of a vehicle footprint, sampled on
    /// a 10 cm grid as CARLA's `URoadMap::Intersect` does.
    pub fn footprint_fractions(&self, footprint: &OrientedBox) -> Fractions {
        let forward = dir_of(footprint.yaw);
        let (mut n, mut off, mut other) = (0usize, 0usize, 0usize);
        for p in footprint.samples(FOOTPRINT_STEP) {
            n += 1;
            match self.surface_at(p) {
                Surface::Lane { dir, .. } if dir.dot(forward) < 0.0 => other += 1,
                Surface::Lane { .. } | Surface::Junction(_) => {}
                Surface::Sidewalk | Surface::Offroad => off += 1,
            }
        }
        Fractions {
            offroad: off as f64 / n as f64,
            otherlane: other as f64 / n as f64,
        }
    }
}

impl Town {
    /// The lane a vehicle at `p` heading `dir` is driving on, and its
    /// distance along it: the road lane under it, or inside a junction the
    /// connector it follows (nearest centre line within half a lane whose
    /// direction agrees). `None` off road or against every lane.
    pub fn locate(&self, p: DVec2, dir: DVec2) -> Option<(LaneId, f64)> {
        match self.surface_at(p) {
            Surface::Lane { lane, .. } => Some((lane, self.lane(lane).line.project(p).s)),
            Surface::Junction(j) => self
                .connectors_of(j)
                .map(|l| (l, self.lane(l).line.project(p)))
                .filter(|(l, pr)| {
                    pr.distance <= self.data.lane_width / 2.0
                        && self.lane(*l).line.direction_at(pr.s).dot(dir) > 0.5
                })
                .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
                .map(|(l, pr)| (l, pr.s)),
            _ => None,
        }
    }

    /// Connector lanes of junction `j`.
    pub fn connectors_of(&self, j: super::JunctionId) -> impl Iterator<Item = LaneId> + '_ {
        self.data
            .lanes
            .iter()
            .filter(move |l| l.junction() == Some(j))
            .map(|l| l.id)
    }
}
