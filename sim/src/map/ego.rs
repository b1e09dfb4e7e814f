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

/// How far from the car an [`Canvas::ego_view`] `metres` across reaches:
/// its far corners, plus a metre. A canvas cut [`Canvas::around`] the car
/// this far holds every pixel the window shows.
pub fn reach(metres: f64) -> f64 {
    metres * (EGO_DOWN * EGO_DOWN + 0.25).sqrt() + 1.0
}

impl Canvas {
    /// The part of the map within `radius` metres of `centre` — a square
    /// cut along whole pixels and clipped to the map — as a canvas of its
    /// own. An episode video draws each frame's world on this cut-out
    /// rather than on a copy of the whole town at 4 px/m (≈ 10 MB a
    /// frame); an [`Canvas::ego_view`] of it shows the whole map's pixels
    /// wherever the window lies within `radius`.
    pub fn around(&self, centre: DVec2, radius: f64) -> Canvas {
        let (cx, cy) = self.view.px64(centre);
        let r = radius.max(0.0) * self.view.k;
        let (w, h) = (f64::from(self.pm.width()), f64::from(self.pm.height()));
        let x0 = (cx - r).floor().clamp(0.0, w);
        let y0 = (cy - r).floor().clamp(0.0, h);
        let x1 = (cx + r).ceil().clamp(x0, w);
        let y1 = (cy + r).ceil().clamp(y0, h);
        let (cw, ch) = ((x1 - x0) as usize, (y1 - y0) as usize);
        let mut pm = Pixmap::new(cw.max(1) as u32, ch.max(1) as u32).expect("a non-empty cut");
        if cw == 0 || ch == 0 {
            // Nothing of the map is near: what the one pixel stands for
            // lies outside it.
            let [r, g, b, a] = OUTSIDE;
            pm.fill(Color::from_rgba8(r, g, b, a));
        }
        let (src, stride) = (self.pm.data(), 4 * self.pm.width() as usize);
        let (x0u, y0u) = (x0 as usize, y0 as usize);
        for (row, dst) in pm
            .data_mut()
            .chunks_exact_mut(4 * cw.max(1))
            .take(ch)
            .enumerate()
        {
            let from = (y0u + row) * stride + 4 * x0u;
            dst[..4 * cw].copy_from_slice(&src[from..from + 4 * cw]);
        }
        let mut view = self.view.clone();
        view.off = (view.off.0 + x0, view.off.1 + y0);
        Canvas {
            pm,
            view,
            caption_y: self.caption_y,
        }
    }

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
        let (w, h) = (f64::from(self.pm.width()), f64::from(self.pm.height()));
        let src = self.pm.data();
        let data = out.data_mut();
        for v in 0..size {
            for u in 0..size {
                let f = (EGO_DOWN * size as f64 - v as f64 - 0.5) * m_per_px;
                let l = (size as f64 / 2.0 - u as f64 - 0.5) * m_per_px;
                let (x, y) = self.view.px64(pos + f * ahead + l * left);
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
            legend_lines: 0,
            route: None,
        };
        Canvas::new(&town, &opts)
    }

    /// The canvas pixel under world point `p`.
    fn at(c: &Canvas, p: DVec2) -> [u8; 3] {
        let (x, y) = c.view.px64(p);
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

    fn town() -> crate::Town {
        crate::Town::load(crate::assets::town_path("Town01")).unwrap()
    }

    #[test]
    fn a_cut_out_shows_the_whole_maps_pixels_in_the_window() {
        let c = canvas();
        let mid = DVec2::new(
            (c.view.lo.x + c.view.hi.x) / 2.0,
            (c.view.lo.y + c.view.hi.y) / 2.0,
        );
        // Near the middle, and at the town's corner where the cut is
        // clipped to the map.
        for (pos, yaw) in [
            (mid, 0.3),
            (mid + DVec2::new(7.3, -2.1), 2.5),
            (c.view.lo, 4.0),
        ] {
            let cut = c.around(pos, reach(50.0));
            assert!(cut.pm.width() < c.pm.width() && cut.pm.height() < c.pm.height());
            let (a, b) = (
                c.ego_view(pos, yaw, 100, 50.0),
                cut.ego_view(pos, yaw, 100, 50.0),
            );
            assert!(a.data() == b.data(), "at {pos} yaw {yaw}");
        }
        // Far outside the town: all grey, as the whole map's window is.
        let far = c.view.lo - DVec2::splat(500.0);
        let cut = c.around(far, reach(10.0));
        assert!(c.ego_view(far, 0.0, 20, 10.0).data() == cut.ego_view(far, 0.0, 20, 10.0).data());
    }

    #[test]
    fn the_world_drawn_on_a_cut_out_is_the_world_drawn_on_the_whole_map() {
        let town = std::sync::Arc::new(town());
        let c = canvas();
        let scenario = crate::world::Scenario {
            town: town.clone(),
            weather: 1,
            vehicles: 20,
            pedestrians: 20,
            seed: 5,
            ego: Some(3),
        };
        let world = crate::world::World::new(scenario).unwrap();
        let m = world.measurements();
        let e = m.ego.unwrap();
        let mut whole = c.clone();
        whole.draw_world(&town, m);
        let mut cut = c.around(e.pos, reach(50.0));
        cut.draw_world(&town, m);
        let (a, b) = (
            whole.ego_view(e.pos, e.yaw, 100, 50.0),
            cut.ego_view(e.pos, e.yaw, 100, 50.0),
        );
        // The ego's magenta is where it is on the whole map; antialiased
        // edges may differ by rounding (the paths' coordinates are f32).
        let magenta = |pm: &Pixmap| {
            (0..100 * 100)
                .filter(|i| pm.data()[4 * i..4 * i + 3] == [255, 0, 200])
                .collect::<Vec<_>>()
        };
        assert!(!magenta(&a).is_empty());
        assert_eq!(magenta(&a), magenta(&b));
        let same = a
            .data()
            .chunks(4)
            .zip(b.data().chunks(4))
            .filter(|(p, q)| p == q)
            .count();
        assert!(same >= 100 * 100 * 99 / 100, "{same} of 10000 pixels equal");
    }
}
