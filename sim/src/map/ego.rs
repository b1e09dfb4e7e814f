//! The ego-centred view of a drawn map: a square window that follows the
//! car, turned so that it drives up the picture, with the route ahead and
//! the traffic around it large enough to see — what an episode video needs
//! beside the whole-town map, where the car is a few pixels.

use glam::DVec2;
use tiny_skia::{Color, Pixmap};

use super::{Canvas, text};

/// Where the car sits in the window: centred across, this far down, so
/// that most of the window shows what lies ahead.
const EGO_DOWN: f64 = 0.7;

/// Grey for what lies outside the town's map.
const OUTSIDE: [u8; 4] = [200, 200, 200, 255];

impl Canvas {
    /// The map around `pos`, turned so that heading `yaw` (rad, counter-
    /// clockwise from east) points up: `size` × `size` pixels covering
    /// `metres` across, the car at the centre horizontally and
    /// [`EGO_DOWN`] of the way down. Sampled nearest-pixel from the canvas
    /// (draw the world on it first), so the canvas's own scale sets the
    /// detail: 4 px/m or more for a 60 m window.
    pub fn ego_view(&self, pos: DVec2, yaw: f64, size: u32, metres: f64) -> Pixmap {
        let mut out = Pixmap::new(size.max(1), size.max(1)).expect("a non-empty window");
        let m_per_px = metres / size.max(1) as f64;
        let ahead = DVec2::new(yaw.cos(), yaw.sin());
        let left = DVec2::new(-ahead.y, ahead.x);
        let (w, h) = (self.pm.width() as f32, self.pm.height() as f32);
        let src = self.pm.data();
        let data = out.data_mut();
        for v in 0..size {
            for u in 0..size {
                let f = (EGO_DOWN * size as f64 - v as f64 - 0.5) * m_per_px;
                let l = (size as f64 / 2.0 - u as f64 - 0.5) * m_per_px;
                let (x, y) = self.view.px(pos + f * ahead + l * left);
                let px = if x >= 0.0 && y >= 0.0 && x < w && y < h {
                    let i = 4 * (y as usize * w as usize + x as usize);
                    [src[i], src[i + 1], src[i + 2], 255]
                } else {
                    OUTSIDE
                };
                let o = 4 * (v * size + u) as usize;
                data[o..o + 4].copy_from_slice(&px);
            }
        }
        out
    }
}

/// Writes `lines` top-left on an ego view, each on its light box.
pub fn caption(pm: &mut Pixmap, lines: &[String]) {
    for (i, line) in lines.iter().enumerate() {
        text::draw(
            pm,
            line,
            6.0,
            6.0 + 14.0 * i as f32,
            1.25,
            Color::BLACK,
            true,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::MapOptions;

    fn canvas() -> Canvas {
        let town = crate::Town::load(crate::assets::town_path("Town01")).unwrap();
        let opts = MapOptions {
            scale: 2.0,
            spawn_points: false,
            spawn_labels: false,
            route: None,
        };
        Canvas::new(&town, &opts)
    }

    /// The canvas pixel under world point `p`.
    fn at(c: &Canvas, p: DVec2) -> [u8; 3] {
        let (x, y) = c.view.px(p);
        let i = 4 * (y as usize * c.pm.width() as usize + x as usize);
        let d = c.pm.data();
        [d[i], d[i + 1], d[i + 2]]
    }

    fn view_px(pm: &Pixmap, u: u32, v: u32) -> [u8; 3] {
        let i = 4 * (v * pm.width() + u) as usize;
        let d = pm.data();
        [d[i], d[i + 1], d[i + 2]]
    }

    #[test]
    fn the_window_turns_with_the_heading_and_puts_the_car_low_in_the_middle() {
        let c = canvas();
        let mid = DVec2::new(
            (c.view.lo.x + c.view.hi.x) / 2.0,
            (c.view.lo.y + c.view.hi.y) / 2.0,
        );
        // 100 px over 50 m: 0.5 m per pixel; the car at (50, 70).
        for yaw in [0.0, 1.0, std::f64::consts::FRAC_PI_2, 3.0] {
            let pm = c.ego_view(mid, yaw, 100, 50.0);
            let ahead = DVec2::new(yaw.cos(), yaw.sin());
            let left = DVec2::new(-ahead.y, ahead.x);
            // Pixel (u, v) shows the world at forward (70 - v - 0.5)·0.5 m
            // and left (50 - u - 0.5)·0.5 m of the car.
            for (u, v) in [(50, 70), (50, 10), (10, 70), (90, 95), (30, 40)] {
                let f = (70.0 - v as f64 - 0.5) * 0.5;
                let l = (50.0 - u as f64 - 0.5) * 0.5;
                assert_eq!(
                    view_px(&pm, u, v),
                    at(&c, mid + f * ahead + l * left),
                    "yaw {yaw}, pixel ({u}, {v})"
                );
            }
        }
    }

    #[test]
    fn outside_the_town_is_grey() {
        let c = canvas();
        let far = DVec2::new(c.view.lo.x - 500.0, c.view.lo.y - 500.0);
        let pm = c.ego_view(far, 0.0, 20, 10.0);
        assert!((0..20).all(|u| view_px(&pm, u, 5) == [200, 200, 200]));
    }
}
