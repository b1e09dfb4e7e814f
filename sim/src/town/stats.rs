//! Figures that describe a town and can be checked against CARLA's: counts,
//! centre-line and lane lengths, and surface areas (measured with the same
//! point query the simulator uses, so they also test it).

use std::f64::consts::FRAC_PI_2;

use glam::DVec2;

use super::{LaneKind, Surface, Town};

/// A town's statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct TownStats {
    /// Junctions with exactly three arms.
    pub t_junctions: usize,
    /// Junctions with four or more arms.
    pub other_junctions: usize,
    /// 90° bends between junctions.
    pub corners: usize,
    /// Two-lane roads (junction to junction).
    pub roads: usize,
    /// Traffic lights.
    pub lights: usize,
    /// Spawn points.
    pub spawn_points: usize,
    /// Road centre-line length through junction centres, metres.
    pub centre_line_m: f64,
    /// Length of road lanes (outside junctions), metres.
    pub road_lanes_m: f64,
    /// Length of junction connectors, metres.
    pub connectors_m: f64,
    /// Number of junction connectors (legal movements).
    pub connectors: usize,
    /// Road surface area including junctions, m².
    pub road_area_m2: f64,
    /// Junction area, m².
    pub junction_area_m2: f64,
    /// Sidewalk area, m².
    pub sidewalk_area_m2: f64,
    /// Buildings, trees, poles, fences.
    pub scenery: [usize; 4],
}

impl Town {
    /// Statistics; areas are sampled on a grid of `step` metres.
    pub fn stats(&self, step: f64) -> TownStats {
        let t = &self.data;
        let corners = t
            .roads
            .iter()
            .map(|r| {
                let turn: f64 = r
                    .centre
                    .windows(3)
                    .map(|w| (w[1] - w[0]).angle_to(w[2] - w[1]).abs())
                    .sum();
                (turn / FRAC_PI_2).round() as usize
            })
            .sum();
        let (mut road_lanes_m, mut connectors_m, mut connectors) = (0.0, 0.0, 0);
        for l in &t.lanes {
            match l.kind {
                LaneKind::Road { .. } => road_lanes_m += l.length(),
                LaneKind::Connector { .. } => {
                    connectors_m += l.length();
                    connectors += 1;
                }
            }
        }
        let (lo, hi) = self.bounds();
        let (nx, ny) = (
            ((hi.x - lo.x) / step) as usize,
            ((hi.y - lo.y) / step) as usize,
        );
        let (mut road, mut junction, mut sidewalk) = (0usize, 0usize, 0usize);
        for iy in 0..ny {
            for ix in 0..nx {
                let p = lo + (DVec2::new(ix as f64, iy as f64) + 0.5) * step;
                match self.surface_at(p) {
                    Surface::Lane { .. } => road += 1,
                    Surface::Junction(_) => {
                        road += 1;
                        junction += 1;
                    }
                    Surface::Sidewalk => sidewalk += 1,
                    Surface::Offroad => {}
                }
            }
        }
        let cell = step * step;
        TownStats {
            t_junctions: t.junctions.iter().filter(|j| j.arms.len() == 3).count(),
            other_junctions: t.junctions.iter().filter(|j| j.arms.len() != 3).count(),
            corners,
            roads: t.roads.len(),
            lights: t.lights.len(),
            spawn_points: t.spawn_points.len(),
            centre_line_m: t
                .roads
                .iter()
                .map(|r| crate::geom::Polyline::new(r.centre.clone()).length())
                .sum(),
            road_lanes_m,
            connectors_m,
            connectors,
            road_area_m2: road as f64 * cell,
            junction_area_m2: junction as f64 * cell,
            sidewalk_area_m2: sidewalk as f64 * cell,
            scenery: [
                t.scenery.buildings.len(),
                t.scenery.trees.len(),
                t.scenery.poles.len(),
                t.scenery.fences.len(),
            ],
        }
    }
}
