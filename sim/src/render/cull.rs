//! What the camera can see, decided on the CPU before anything is uploaded:
//! a software rasteriser pays for every vertex it is given, seen or not.

use glam::{DMat4, DVec3, DVec4};

use super::boxes::BoxInstance;

/// The view frustum as six planes (inside: `n·p + d ≥ 0`) and a draw
/// distance around the eye.
pub struct Frustum {
    planes: [DVec4; 6],
    eye: DVec3,
    reach: f64,
}

impl Frustum {
    /// The frustum of `view_proj` (wgpu's depth 0..1), cut at `reach`
    /// metres from `eye`.
    pub fn new(view_proj: DMat4, eye: DVec3, reach: f64) -> Self {
        let (r0, r1, r2, r3) = (
            view_proj.row(0),
            view_proj.row(1),
            view_proj.row(2),
            view_proj.row(3),
        );
        Self {
            planes: [r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2],
            eye,
            reach,
        }
    }

    /// Whether a sphere may show: within reach and touching every plane.
    pub fn sees(&self, centre: DVec3, radius: f64) -> bool {
        centre.distance(self.eye) < self.reach + radius
            && self
                .planes
                .iter()
                .all(|p| p.truncate().dot(centre) + p.w >= -radius * p.truncate().length())
    }

    /// Whether any of a box may show (its bounding sphere).
    pub fn sees_box(&self, b: &BoxInstance) -> bool {
        let (c, r) = bounding_sphere(b);
        self.sees(c, r)
    }
}

/// A box's bounding sphere: centre and radius.
pub fn bounding_sphere(b: &BoxInstance) -> (DVec3, f64) {
    (b.centre(), b.half().length())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraSpec;
    use glam::DVec2;

    #[test]
    fn sees_ahead_not_behind_beside_or_beyond_reach() {
        let cam = CameraSpec::default();
        // A car at the origin heading +x.
        let pose = cam.pose(DVec2::ZERO, 0.0);
        let f = Frustum::new(
            cam.projection_matrix(0.1, 1000.0) * cam.view_matrix(&pose),
            pose.eye,
            150.0,
        );
        assert!(f.sees(DVec3::new(20.0, 0.0, 1.0), 0.5), "ahead");
        assert!(!f.sees(DVec3::new(-10.0, 0.0, 1.0), 0.5), "behind");
        // 100° horizontal field of view: 45° off axis shows, 60° does not.
        assert!(f.sees(DVec3::new(20.0, 19.0, 1.0), 0.1));
        assert!(!f.sees(DVec3::new(20.0, 35.0, 1.0), 0.1));
        // Partly inside counts.
        assert!(f.sees(DVec3::new(20.0, 35.0, 1.0), 15.0));
        assert!(!f.sees(DVec3::new(200.0, 0.0, 1.0), 1.0), "beyond reach");
        // Points the camera projects into the image are all seen.
        let mut inside = 0;
        for x in (5..150).step_by(5) {
            for y in (-60..=60).step_by(5) {
                for z in [0.0, 2.0, 10.0] {
                    let p = DVec3::new(x as f64, y as f64, z);
                    let Some(px) = cam.project(&pose, p) else {
                        continue;
                    };
                    if p.distance(pose.eye) >= 150.0 {
                        continue; // beyond reach: culled on purpose
                    }
                    if (0.0..200.0).contains(&px.x) && (0.0..88.0).contains(&px.y) {
                        inside += 1;
                        assert!(f.sees(p, 0.01), "{p} lands at {px} yet is culled");
                    }
                }
            }
        }
        assert!(inside > 100, "only {inside} probe points in view");
    }
}
