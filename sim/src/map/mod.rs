//! Bird's-eye pictures of a town (`sim map`): road surface, sidewalks,
//! lots, lanes with their directions, junctions, traffic lights, numbered
//! spawn points, and optionally a route coloured by its commands; the
//! world's moving things drawn on it, an ego-centred window of it
//! ([`ego`]) for episode videos, and routes in one colour each
//! ([`Canvas::route_line`]) for pictures per route.

mod base;
pub mod ego;
mod overlay;
pub mod text;

use glam::DVec2;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::route::{Command, Route};
use crate::town::{Rgb, Town};

/// What to draw.
#[derive(Clone, Debug)]
pub struct MapOptions {
    /// Pixels per metre.
    pub scale: f64,
    /// Draw spawn points (arrows).
    pub spawn_points: bool,
    /// Label spawn points with their numbers.
    pub spawn_labels: bool,
    /// Lines of a legend ([`Canvas::legend`]) to leave room for above the
    /// town, besides the route's own.
    pub legend_lines: usize,
    /// Route to overlay, with a caption.
    pub route: Option<(Route, String)>,
}

impl Default for MapOptions {
    fn default() -> Self {
        Self {
            scale: 3.0,
            spawn_points: true,
            spawn_labels: true,
            legend_lines: 0,
            route: None,
        }
    }
}

impl MapOptions {
    /// Height of the band above the town, px: the town's name (36 px), the
    /// route's label and legend when there is a route, and
    /// [`MapOptions::legend_lines`] lines of a caller's legend. Whoever
    /// reads a map's picture below the band asks here.
    pub fn header_px(&self) -> f64 {
        let route_px = if self.route.is_some() { 114.0 } else { 0.0 };
        36.0 + route_px + self.legend_lines as f64 * f64::from(LEGEND_LINE_PX)
    }
}

/// Colour of a command on maps and in legends.
pub fn command_color(c: Command) -> Rgb {
    match c {
        Command::LaneFollow => [40, 110, 255],
        Command::Left => [255, 140, 0],
        Command::Right => [220, 0, 200],
        Command::Straight => [0, 200, 200],
        Command::ReachGoal => [0, 190, 0],
    }
}

fn rgb(c: Rgb) -> Color {
    Color::from_rgba8(c[0], c[1], c[2], 255)
}

fn paint(c: Color) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(c);
    p.anti_alias = true;
    p
}

/// World metres to a canvas's pixels: the town's box `lo`..`hi` at `k`
/// px/m, less the whole-pixel offset `off` of a canvas cut out of a
/// larger one ([`Canvas::around`]; zero for a whole map).
#[derive(Clone)]
struct View {
    lo: DVec2,
    hi: DVec2,
    k: f64,
    off: (f64, f64),
}

impl View {
    fn px(&self, p: DVec2) -> (f32, f32) {
        let (x, y) = self.px64(p);
        (x as f32, y as f32)
    }

    /// [`View::px`] unrounded: a cut-out's pixel is then exactly its
    /// parent's less the offset (both are whole numbers below 2⁵²).
    fn px64(&self, p: DVec2) -> (f64, f64) {
        (
            (p.x - self.lo.x) * self.k - self.off.0,
            (self.hi.y - p.y) * self.k - self.off.1,
        )
    }
}

fn polyline(view: &View, pts: &[DVec2]) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    for (i, p) in pts.iter().enumerate() {
        let (x, y) = view.px(*p);
        if i == 0 {
            pb.move_to(x, y)
        } else {
            pb.line_to(x, y)
        }
    }
    pb.finish()
}

fn polygon(view: &View, pts: &[DVec2]) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    for (i, p) in pts.iter().enumerate() {
        let (x, y) = view.px(*p);
        if i == 0 {
            pb.move_to(x, y)
        } else {
            pb.line_to(x, y)
        }
    }
    pb.close();
    pb.finish()
}

fn stroke(width: f32) -> Stroke {
    Stroke {
        width,
        line_cap: tiny_skia::LineCap::Round,
        line_join: tiny_skia::LineJoin::Round,
        ..Stroke::default()
    }
}

fn circle(pm: &mut Pixmap, view: &View, p: DVec2, r: f32, c: Color) {
    let (x, y) = view.px(p);
    if let Some(path) = PathBuilder::from_circle(x, y, r) {
        pm.fill_path(
            &path,
            &paint(c),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}

fn arrow(pm: &mut Pixmap, view: &View, at: DVec2, dir: DVec2, size: f64, c: Color) {
    let n = dir.perp();
    let tri = [
        at + dir * size,
        at - dir * size * 0.6 + n * size * 0.6,
        at - dir * size * 0.6 - n * size * 0.6,
    ];
    if let Some(path) = polygon(view, &tri) {
        pm.fill_path(
            &path,
            &paint(c),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}

/// Draws the town; returns an RGBA image.
pub fn draw(town: &Town, opts: &MapOptions) -> image::RgbaImage {
    Canvas::new(town, opts).to_image()
}

/// A drawn town map that moving things can be drawn on.
#[derive(Clone)]
pub struct Canvas {
    pm: Pixmap,
    view: View,
    /// Where [`Canvas::caption`] writes: below the route's label and
    /// legend when the map has them, so a video's caption never covers
    /// them.
    caption_y: f32,
}

impl Canvas {
    /// The town's map as [`draw`] makes it.
    pub fn new(town: &Town, opts: &MapOptions) -> Self {
        let (pm, view) = base::base(town, opts);
        let caption_y = if opts.route.is_some() {
            // The text's box reaches 2 px above it.
            LEGEND_END_Y + 2.0
        } else {
            HEADER_TEXT_Y
        };
        Self {
            pm,
            view,
            caption_y,
        }
    }

    /// Draws the world's vehicles, pedestrians, light states and ego.
    pub fn draw_world(&mut self, town: &Town, m: &crate::world::Measurements) {
        use crate::world::LightState;
        let (pm, view) = (&mut self.pm, &self.view);
        for (l, state) in town.lights().iter().zip(&m.lights) {
            let c = match state {
                LightState::Green => Color::from_rgba8(0, 230, 0, 255),
                LightState::Yellow => Color::from_rgba8(255, 210, 0, 255),
                LightState::Red => Color::from_rgba8(255, 30, 30, 255),
            };
            circle(pm, view, l.pos, (view.k * 1.6) as f32, Color::BLACK);
            circle(pm, view, l.pos, (view.k * 1.2) as f32, c);
        }
        let boxed = |pm: &mut Pixmap, a: &crate::world::AgentState, fill: Color| {
            if let Some(path) = polygon(view, &a.footprint().corners()) {
                pm.fill_path(
                    &path,
                    &paint(fill),
                    FillRule::Winding,
                    Transform::identity(),
                    None,
                );
                pm.stroke_path(
                    &path,
                    &paint(Color::BLACK),
                    &stroke(1.0),
                    Transform::identity(),
                    None,
                );
            }
        };
        for v in &m.vehicles {
            boxed(pm, v, Color::from_rgba8(0, 210, 255, 255));
        }
        for p in &m.pedestrians {
            circle(
                pm,
                view,
                p.pos,
                (view.k * 0.6).max(1.5) as f32,
                Color::from_rgba8(255, 120, 0, 255),
            );
        }
        if let Some(e) = &m.ego {
            let a = crate::world::AgentState {
                pos: e.pos,
                yaw: e.yaw,
                speed: e.speed,
                size: (4.5, 1.9),
            };
            boxed(pm, &a, Color::from_rgba8(255, 0, 200, 255));
        }
    }

    /// Writes a caption in the top-left corner, below the town's name (and
    /// below the route's label and legend, when there is a route).
    pub fn caption(&mut self, text: &str) {
        text::draw(
            &mut self.pm,
            text,
            10.0,
            self.caption_y,
            1.5,
            Color::BLACK,
            true,
        );
    }

    /// The picture.
    pub fn to_image(&self) -> image::RgbaImage {
        image_of(&self.pm)
    }
}

/// A drawn pixmap (a map, an ego window) as an RGBA image.
pub fn image_of(pm: &Pixmap) -> image::RgbaImage {
    let mut img = image::RgbaImage::from_raw(pm.width(), pm.height(), pm.data().to_vec())
        .expect("pixmap matches its size");
    // tiny-skia stores premultiplied alpha; everything we draw is opaque.
    for p in img.pixels_mut() {
        p.0[3] = 255;
    }
    img
}

/// Top of the first line of text under the town's name, px.
const HEADER_TEXT_Y: f32 = 30.0;
/// Height of the route's label line, px.
const ROUTE_LABEL_PX: f32 = 24.0;
/// Height of one legend line (one per command), px.
const LEGEND_LINE_PX: f32 = 16.0;
/// Where the route's label and its five-line legend end, px.
const LEGEND_END_Y: f32 = HEADER_TEXT_Y + ROUTE_LABEL_PX + 5.0 * LEGEND_LINE_PX;

/// Writes `text` in black on a white box into an RGB image at (x, y).
pub fn label(img: &mut image::RgbImage, text: &str, x: u32, y: u32) {
    let w = (text::width(text, 1.0) as u32 + 4).min(img.width().saturating_sub(x));
    let Some(mut pm) = Pixmap::new(w.max(1), 12) else {
        return;
    };
    pm.fill(Color::WHITE);
    text::draw(&mut pm, text, 2.0, 2.0, 1.0, Color::BLACK, false);
    for py in 0..12.min(img.height().saturating_sub(y)) {
        for px in 0..w {
            let p = pm.pixel(px, py).expect("inside the pixmap");
            img.put_pixel(x + px, y + py, image::Rgb([p.red(), p.green(), p.blue()]));
        }
    }
}
