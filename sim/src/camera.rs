//! The benchmark camera, as a projection. CARLA's benchmarks used an
//! 800×600 camera with a 100° horizontal field of view, 2.0 m ahead of the
//! car's centre and 1.4 m up, pitched 15° down; SAM keeps image rows
//! 90..485 (a 395-row band, Python's `image[90:485]`) and resizes it to
//! 200×88. Rendering that band directly at 200×88 needs an off-centre
//! frustum with non-square pixels; this module computes it, so the renderer
//! and every test agree on where a world point lands.

use glam::{DMat4, DVec2, DVec3, DVec4};

/// Where the camera sits on the car and what it sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSpec {
    /// Full sensor size, pixels.
    pub full: (u32, u32),
    /// Horizontal field of view, degrees.
    pub fov_deg: f64,
    /// Offset from the car's centre: forward, left, up, metres.
    pub mount: DVec3,
    /// Pitch, degrees (negative looks down).
    pub pitch_deg: f64,
    /// Rows of the full image kept: `first..end`.
    pub rows: (u32, u32),
    /// Output size, pixels (width, height).
    pub out: (u32, u32),
}

impl Default for CameraSpec {
    /// CARLA 0.8.4's benchmark camera as SAM used it.
    fn default() -> Self {
        Self {
            full: (800, 600),
            fov_deg: 100.0,
            mount: DVec3::new(2.0, 0.0, 1.4),
            pitch_deg: -15.0,
            rows: (90, 485),
            out: (200, 88),
        }
    }
}

/// Pinhole intrinsics in continuous pixel coordinates (pixel `i` covers
/// `[i, i + 1)`; `v` grows downwards).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal lengths, pixels.
    pub fx: f64,
    /// Vertical focal length, pixels.
    pub fy: f64,
    /// Principal point, pixels.
    pub cx: f64,
    /// Vertical principal point, pixels.
    pub cy: f64,
    /// Image size, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

/// A camera pose in the world: eye and orthonormal axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPose {
    /// Eye position.
    pub eye: DVec3,
    /// Viewing direction.
    pub forward: DVec3,
    /// Image right.
    pub right: DVec3,
    /// Image up.
    pub up: DVec3,
}

impl CameraSpec {
    /// Intrinsics of the full 800×600 sensor.
    pub fn full_intrinsics(&self) -> Intrinsics {
        let f = self.full.0 as f64 / 2.0 / (self.fov_deg.to_radians() / 2.0).tan();
        Intrinsics {
            fx: f,
            fy: f,
            cx: self.full.0 as f64 / 2.0,
            cy: self.full.1 as f64 / 2.0,
            width: self.full.0,
            height: self.full.1,
        }
    }

    /// Intrinsics of the cropped and resized 200×88 image.
    pub fn intrinsics(&self) -> Intrinsics {
        let full = self.full_intrinsics();
        let sx = self.out.0 as f64 / self.full.0 as f64;
        let sy = self.out.1 as f64 / (self.rows.1 - self.rows.0) as f64;
        Intrinsics {
            fx: full.fx * sx,
            fy: full.fy * sy,
            cx: full.cx * sx,
            cy: (full.cy - self.rows.0 as f64) * sy,
            width: self.out.0,
            height: self.out.1,
        }
    }

    /// The camera's pose for a car at `pos` heading `yaw` on flat ground.
    pub fn pose(&self, pos: DVec2, yaw: f64) -> CameraPose {
        let (s, c) = yaw.sin_cos();
        let eye = DVec3::new(
            pos.x + c * self.mount.x - s * self.mount.y,
            pos.y + s * self.mount.x + c * self.mount.y,
            self.mount.z,
        );
        let p = self.pitch_deg.to_radians();
        let forward = DVec3::new(p.cos() * c, p.cos() * s, p.sin());
        let right = DVec3::new(s, -c, 0.0);
        CameraPose {
            eye,
            forward,
            right,
            up: right.cross(forward),
        }
    }

    /// Where world point `p` lands in the 200×88 image (continuous pixel
    /// coordinates), or `None` behind the camera.
    pub fn project(&self, pose: &CameraPose, p: DVec3) -> Option<DVec2> {
        project_with(&self.intrinsics(), pose, p)
    }

    /// World-to-camera matrix (camera looks along −z, y up, x right).
    pub fn view_matrix(&self, pose: &CameraPose) -> DMat4 {
        let (r, u, f) = (pose.right, pose.up, pose.forward);
        DMat4::from_cols_array_2d(&[
            [r.x, r.y, r.z, -r.dot(pose.eye)],
            [u.x, u.y, u.z, -u.dot(pose.eye)],
            [-f.x, -f.y, -f.z, f.dot(pose.eye)],
            [0.0, 0.0, 0.0, 1.0],
        ])
        .transpose()
    }

    /// Camera-to-clip matrix for wgpu (depth 0 at `near`, 1 at `far`): the
    /// off-centre frustum of the 200×88 band.
    pub fn projection_matrix(&self, near: f64, far: f64) -> DMat4 {
        let k = self.intrinsics();
        let (w, h) = (k.width as f64, k.height as f64);
        let a = far / (near - far);
        DMat4::from_cols_array_2d(&[
            [2.0 * k.fx / w, 0.0, 1.0 - 2.0 * k.cx / w, 0.0],
            [0.0, 2.0 * k.fy / h, 2.0 * k.cy / h - 1.0, 0.0],
            [0.0, 0.0, a, a * near],
            [0.0, 0.0, -1.0, 0.0],
        ])
        .transpose()
    }
}

/// Projection through any intrinsics.
pub fn project_with(k: &Intrinsics, pose: &CameraPose, p: DVec3) -> Option<DVec2> {
    let d = p - pose.eye;
    let z = d.dot(pose.forward);
    if z <= 1e-9 {
        return None;
    }
    Some(DVec2::new(
        k.cx + k.fx * d.dot(pose.right) / z,
        k.cy - k.fy * d.dot(pose.up) / z,
    ))
}

/// Pixel coordinates of a clip-space point (after the matrices).
pub fn clip_to_pixel(clip: DVec4, width: u32, height: u32) -> DVec2 {
    let ndc = clip.truncate() / clip.w;
    DVec2::new(
        (ndc.x + 1.0) / 2.0 * width as f64,
        (1.0 - ndc.y) / 2.0 * height as f64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> Vec<DVec3> {
        let mut v = Vec::new();
        for x in [3.0, 8.0, 20.0, 60.0] {
            for y in [-6.0, -1.0, 0.0, 2.5, 9.0] {
                for z in [0.0, 1.0, 4.0] {
                    v.push(DVec3::new(x, y, z));
                }
            }
        }
        v
    }

    /// Rendering at 200×88 directly puts every point where cropping rows
    /// 90..485 of the 800×600 image and resizing it would.
    #[test]
    fn direct_band_matches_crop_and_resize() {
        let cam = CameraSpec::default();
        let pose = cam.pose(DVec2::new(10.0, -4.0), 0.3);
        let full = cam.full_intrinsics();
        for p in points() {
            let local = DVec2::new(p.x, p.y);
            let (s, c) = 0.3f64.sin_cos();
            let world = DVec3::new(
                10.0 + c * local.x - s * local.y,
                -4.0 + s * local.x + c * local.y,
                p.z,
            );
            let (Some(big), Some(small)) =
                (project_with(&full, &pose, world), cam.project(&pose, world))
            else {
                continue;
            };
            let expect = DVec2::new(big.x * 200.0 / 800.0, (big.y - 90.0) * 88.0 / 395.0);
            assert!(small.distance(expect) < 1e-9, "{p}: {small} vs {expect}");
        }
    }

    #[test]
    fn matrices_agree_with_the_pinhole() {
        let cam = CameraSpec::default();
        let pose = cam.pose(DVec2::new(-3.0, 7.0), -2.0);
        let m = cam.projection_matrix(0.1, 500.0) * cam.view_matrix(&pose);
        for p in points() {
            let (s, c) = (-2.0f64).sin_cos();
            let world = DVec3::new(-3.0 + c * p.x - s * p.y, 7.0 + s * p.x + c * p.y, p.z);
            let Some(px) = cam.project(&pose, world) else {
                continue;
            };
            let clip = m * world.extend(1.0);
            let q = clip_to_pixel(clip, 200, 88);
            assert!(q.distance(px) < 1e-6, "{p}: {q} vs {px}");
            let depth = clip.z / clip.w;
            assert!((0.0..=1.0).contains(&depth));
        }
    }

    #[test]
    fn known_views() {
        let cam = CameraSpec::default();
        let k = cam.intrinsics();
        assert!(
            (k.fx - 83.9099).abs() < 1e-3 && (k.fy - 74.7763).abs() < 1e-3,
            "{k:?}"
        );
        assert!((k.cx - 100.0).abs() < 1e-12 && (k.cy - 46.7848).abs() < 1e-3);
        let pose = cam.pose(DVec2::ZERO, 0.0);
        // The optical axis hits the ground 1.4 / tan 15° = 5.22 m ahead of the lens.
        let ground = DVec3::new(2.0 + 1.4 / 15f64.to_radians().tan(), 0.0, 0.0);
        assert!(
            cam.project(&pose, ground)
                .unwrap()
                .distance(DVec2::new(k.cx, k.cy))
                < 1e-9
        );
        // Straight ahead on the road stays on the middle column; left is left.
        assert!((cam.project(&pose, DVec3::new(15.0, 0.0, 0.0)).unwrap().x - 100.0).abs() < 1e-9);
        assert!(cam.project(&pose, DVec3::new(15.0, 2.0, 0.0)).unwrap().x < 100.0);
        // Behind the camera is not in view.
        assert!(cam.project(&pose, DVec3::new(-5.0, 0.0, 1.0)).is_none());
        // The band's bottom edge looks 44° down: the nearest road seen is ≈ 3.5 m ahead of the car.
        let bottom = cam
            .project(
                &pose,
                DVec3::new(2.0 + 1.4 / (15f64 + 35.0).to_radians().tan(), 0.0, 0.0),
            )
            .unwrap();
        assert!(
            bottom.y > 88.0,
            "the bottom edge is beyond the nearest ground seen"
        );
    }
}
