//! The camera's per-frame uniforms: the [`Globals`] block the shader reads
//! (matrices, sun, sky, ground map, shade map), computed by one pure
//! function of the frame's view, weather and ground. It is its own file so
//! the lighting arithmetic can be read and unit-tested without a graphics
//! device, apart from the renderer's GPU plumbing.

use bytemuck::{Pod, Zeroable};
use glam::{DMat4, DVec3};

use super::ground::GroundMap;
use crate::weather::Weather;

/// The uniform block `globals` of `shader.wgsl`, byte for byte: the field
/// order and `#[repr(C)]` layout are the shader's, so do not reorder.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct Globals {
    pub(super) view_proj: [[f32; 4]; 4],
    pub(super) inv_view_proj: [[f32; 4]; 4],
    pub(super) eye: [f32; 4],
    pub(super) sun_dir: [f32; 4],
    pub(super) sun_color: [f32; 4],
    pub(super) zenith: [f32; 4],
    pub(super) horizon: [f32; 4],
    pub(super) params: [f32; 4],
    pub(super) ground: [f32; 4],
    pub(super) misc: [f32; 4],
    pub(super) ambient: [f32; 4],
    pub(super) ground_sun: [f32; 4],
    pub(super) shade: [f32; 4],
    pub(super) shadow_ratio: [f32; 4],
}

/// The uniforms of one frame: seen through `view_proj_d` from `eye`, under
/// `weather`, over the ground `map`, at simulation frame `frame` (which
/// animates rain, wrapped at 1024 so f32 keeps it exact), with the sun's
/// shade-height map at `shade` (west and north edges, width and height in
/// cells, as [`super::scene::SunGround::shade`]). Pure, so tests can check
/// the lighting without a device.
pub(super) fn globals(
    view_proj_d: DMat4,
    eye: DVec3,
    weather: &Weather,
    map: &GroundMap,
    frame: u64,
    shade: (f64, f64, usize, usize),
) -> Globals {
    let view_proj = view_proj_d.as_mat4();
    let sun = weather.sun_direction();
    let c = |rgb: [u8; 3], w: f32| {
        [
            rgb[0] as f32 / 255.0,
            rgb[1] as f32 / 255.0,
            rgb[2] as f32 / 255.0,
            w,
        ]
    };
    let sky_light = c(weather.sky_zenith, 1.0);
    let ambient = weather.ambient as f32;
    let sun_color = c(weather.sun_color, 1.0);
    let on_ground = weather.sun_intensity as f32 * 1.1 * (sun[2] as f32).max(0.0);
    // Sky light (bluish under a clear sky) and the sun's on flat ground.
    let sky = [0, 1, 2].map(|i| ambient * (0.6 * sky_light[i] + 0.4));
    let direct = [0, 1, 2].map(|i| sun_color[i] * on_ground);
    Globals {
        view_proj: view_proj.to_cols_array_2d(),
        inv_view_proj: view_proj.inverse().to_cols_array_2d(),
        eye: [eye.x as f32, eye.y as f32, eye.z as f32, 1.0],
        sun_dir: [
            sun[0] as f32,
            sun[1] as f32,
            sun[2] as f32,
            weather.sun_intensity as f32,
        ],
        sun_color,
        zenith: sky_light,
        horizon: c(weather.sky_horizon, weather.visibility_m as f32),
        params: [
            ambient,
            weather.wetness as f32,
            weather.puddles as f32,
            weather.rain as f32,
        ],
        ground: [
            map.lo.x as f32,
            map.lo.y as f32,
            (1.0 / (map.hi.x - map.lo.x)) as f32,
            (1.0 / (map.hi.y - map.lo.y)) as f32,
        ],
        misc: [
            (frame % 1024) as f32,
            map.width as f32,
            map.height as f32,
            weather.cloudiness as f32,
        ],
        ambient: [sky[0], sky[1], sky[2], 0.0],
        ground_sun: [direct[0], direct[1], direct[2], 0.0],
        shadow_ratio: [
            sky[0] / (sky[0] + direct[0]).max(1e-3),
            sky[1] / (sky[1] + direct[1]).max(1e-3),
            sky[2] / (sky[2] + direct[2]).max(1e-3),
            1.0,
        ],
        shade: [
            shade.0 as f32,
            shade.1 as f32,
            shade.2 as f32,
            shade.3 as f32,
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraSpec;
    use glam::{DVec2, Mat4};

    /// A clear-noon-like weather with the sun at `altitude_deg`.
    fn weather(altitude_deg: f64) -> Weather {
        Weather {
            id: 1,
            name: "test".into(),
            sun_altitude_deg: altitude_deg,
            sun_azimuth_deg: 30.0,
            sun_color: [255, 240, 220],
            sun_intensity: 0.9,
            sky_zenith: [100, 150, 250],
            sky_horizon: [200, 210, 230],
            ambient: 0.5,
            cloudiness: 0.2,
            rain: 0.0,
            puddles: 0.0,
            wetness: 0.0,
            visibility_m: 800.0,
        }
    }

    /// A 100 m × 50 m ground map (no texels: `globals` reads only its extent).
    fn map() -> GroundMap {
        GroundMap {
            lo: DVec2::new(-20.0, -10.0),
            hi: DVec2::new(80.0, 40.0),
            width: 800,
            height: 400,
            albedo: Vec::new(),
            classes: Vec::new(),
            surface: Vec::new(),
        }
    }

    /// The renderer's camera for a car at (3, −2) heading 0.7 rad.
    fn uniforms_at(w: &Weather, frame: u64) -> Globals {
        let cam = CameraSpec::default();
        let pose = cam.pose(DVec2::new(3.0, -2.0), 0.7);
        let view_proj = cam.projection_matrix(0.1, 1000.0) * cam.view_matrix(&pose);
        globals(view_proj, pose.eye, w, &map(), frame, (-5.0, 30.0, 64, 32))
    }

    #[test]
    fn the_inverse_view_projection_undoes_the_view_projection() {
        let g = uniforms_at(&weather(60.0), 7);
        let vp = Mat4::from_cols_array_2d(&g.view_proj);
        let inv = Mat4::from_cols_array_2d(&g.inv_view_proj);
        assert!(
            (vp * inv).abs_diff_eq(Mat4::IDENTITY, 1e-3),
            "view_proj × inv_view_proj = {:?}",
            vp * inv
        );
        assert!(!vp.abs_diff_eq(Mat4::IDENTITY, 1e-3), "a real projection");
    }

    #[test]
    fn a_sun_below_the_horizon_lights_the_ground_with_the_sky_alone() {
        let g = uniforms_at(&weather(-10.0), 0);
        assert!(g.sun_dir[2] < 0.0);
        assert_eq!(g.ground_sun, [0.0; 4]);
        // All light is sky light, so a shadow takes nothing away.
        assert_eq!(g.shadow_ratio, [1.0; 4]);
        assert!(g.ambient[..3].iter().all(|&v| v > 0.0));
    }

    #[test]
    fn shadow_ratio_is_the_sky_share_of_the_light_and_misc_wraps_the_frame() {
        let g = uniforms_at(&weather(60.0), 5000);
        for i in 0..3 {
            let (sky, direct) = (g.ambient[i], g.ground_sun[i]);
            assert!(direct > 0.02, "channel {i}: the sun is up");
            let ratio = g.shadow_ratio[i];
            assert!(ratio > 0.0, "channel {i}: ratio {ratio}");
            assert!(ratio < 1.0, "channel {i}: a shadow darkens ({ratio})");
            assert!(
                (ratio * (sky + direct) - sky).abs() < 1e-6,
                "channel {i}: {ratio} is not {sky} / ({sky} + {direct})"
            );
        }
        assert_eq!(g.misc[0], (5000 % 1024) as f32);
        assert_eq!(g.misc[0], 904.0);
        assert_eq!((g.misc[1], g.misc[2]), (800.0, 400.0));
        assert!((g.ground[2] * 100.0 - 1.0).abs() < 1e-6);
        assert_eq!(g.shade, [-5.0, 30.0, 64.0, 32.0]);
    }
}
