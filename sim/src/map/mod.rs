//! Bird's-eye pictures of a town (`sim map`): road surface, sidewalks,
//! lots, lanes with their directions, junctions, traffic lights, numbered
//! spawn points, and optionally a route coloured by its commands.

pub mod text;

use glam::DVec2;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::geom::dir_of;
use crate::route::{Command, Route};
use crate::town::{LaneKind, Rgb, Surface, Town};

/// What to draw.
#[derive(Clone, Debug)]
pub struct MapOptions {
    /// Pixels per metre.
    pub scale: f64,
    /// Draw spawn points (arrows).
    pub spawn_points: bool,
    /// Label spawn points with their numbers.
    pub spawn_labels: bool,
    /// Route to overlay, with a caption.
    pub route: Option<(Route, String)>,
}

impl Default for MapOptions {
    fn default() -> Self {
        Self {
            scale: 3.0,
            spawn_points: true,
            spawn_labels: true,
            route: None,
        }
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

#[derive(Clone)]
struct View {
    lo: DVec2,
    hi: DVec2,
    k: f64,
}

impl View {
    fn px(&self, p: DVec2) -> (f32, f32) {
        (
            ((p.x - self.lo.x) * self.k) as f32,
            ((self.hi.y - p.y) * self.k) as f32,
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
        let (pm, view) = base(town, opts);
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
        let mut img =
            image::RgbaImage::from_raw(self.pm.width(), self.pm.height(), self.pm.data().to_vec())
                .expect("pixmap matches its size");
        // tiny-skia stores premultiplied alpha; everything we draw is opaque.
        for p in img.pixels_mut() {
            p.0[3] = 255;
        }
        img
    }
}

/// Top of the first line of text under the town's name, px.
const HEADER_TEXT_Y: f32 = 30.0;
/// Height of the route's label line, px.
const ROUTE_LABEL_PX: f32 = 24.0;
/// Height of one legend line (one per command), px.
const LEGEND_LINE_PX: f32 = 16.0;
/// Where the route's label and its five-line legend end, px.
const LEGEND_END_Y: f32 = HEADER_TEXT_Y + ROUTE_LABEL_PX + 5.0 * LEGEND_LINE_PX;

fn base(town: &Town, opts: &MapOptions) -> (Pixmap, View) {
    let style = &town.scenery().style;
    // Everything the town holds, plus a band on top for the title and legend.
    let (mut lo, mut hi) = town.bounds();
    for b in &town.scenery().buildings {
        let fp = crate::geom::OrientedBox {
            centre: b.centre,
            yaw: b.yaw,
            half_extents: b.size / 2.0,
        };
        for c in fp.corners() {
            lo = lo.min(c - 2.0);
            hi = hi.max(c + 2.0);
        }
    }
    let header_px = if opts.route.is_some() { 150.0 } else { 36.0 };
    hi.y += header_px / opts.scale;
    let view = View {
        lo,
        hi,
        k: opts.scale,
    };
    let (w, h) = (
        ((hi.x - lo.x) * opts.scale).ceil() as u32,
        ((hi.y - lo.y) * opts.scale).ceil() as u32,
    );
    let mut pm = Pixmap::new(w, h).expect("map size is positive");

    // Surfaces, one query per pixel.
    let asphalt = style.asphalt;
    let junction = asphalt.map(|c| c.saturating_add(18));
    {
        let data = pm.data_mut();
        for y in 0..h {
            for x in 0..w {
                let p = DVec2::new(
                    lo.x + (x as f64 + 0.5) / opts.scale,
                    hi.y - (y as f64 + 0.5) / opts.scale,
                );
                let c = match town.surface_at(p) {
                    Surface::Lane { .. } => asphalt,
                    Surface::Junction(_) => junction,
                    Surface::Sidewalk => style.sidewalk,
                    Surface::Offroad => style.ground,
                };
                let i = ((y * w + x) * 4) as usize;
                data[i..i + 4].copy_from_slice(&[c[0], c[1], c[2], 255]);
            }
        }
    }
    let sc = town.scenery();
    for b in &sc.buildings {
        let fp = crate::geom::OrientedBox {
            centre: b.centre,
            yaw: b.yaw,
            half_extents: b.size / 2.0,
        };
        if let Some(path) = polygon(&view, &fp.corners()) {
            pm.fill_path(
                &path,
                &paint(rgb(sc.style.roofs[b.roof as usize])),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
            pm.stroke_path(
                &path,
                &paint(rgb(sc.style.facades[b.facade as usize])),
                &stroke(2.0),
                Transform::identity(),
                None,
            );
        }
    }
    for f in &sc.fences {
        if let Some(path) = polyline(&view, &[f.from, f.to]) {
            pm.stroke_path(
                &path,
                &paint(Color::from_rgba8(120, 90, 60, 255)),
                &stroke(1.5),
                Transform::identity(),
                None,
            );
        }
    }
    for t in &sc.trees {
        circle(
            &mut pm,
            &view,
            t.pos,
            (t.crown * opts.scale) as f32,
            rgb(sc.style.foliage[t.foliage as usize]),
        );
    }
    for p in &sc.poles {
        circle(
            &mut pm,
            &view,
            p.pos,
            1.5,
            Color::from_rgba8(60, 60, 60, 255),
        );
    }

    // Lanes: road lanes with direction arrows, connectors thin.
    let lane_c = Color::from_rgba8(255, 255, 255, 110);
    let conn_c = Color::from_rgba8(255, 230, 120, 90);
    for l in town.lanes() {
        let road = matches!(l.kind, LaneKind::Road { .. });
        if let Some(path) = polyline(&view, &l.points) {
            pm.stroke_path(
                &path,
                &paint(if road { lane_c } else { conn_c }),
                &stroke(if road { 1.2 } else { 0.8 }),
                Transform::identity(),
                None,
            );
        }
        if road {
            let mut s = 10.0;
            while s < l.length() - 5.0 {
                arrow(
                    &mut pm,
                    &view,
                    l.line.point_at(s),
                    l.line.direction_at(s),
                    1.6,
                    Color::from_rgba8(255, 255, 255, 200),
                );
                s += 25.0;
            }
        }
    }
    for j in town.junctions() {
        let hs = j.half_size;
        let sq = [
            j.centre + DVec2::new(-hs, -hs),
            j.centre + DVec2::new(hs, -hs),
            j.centre + DVec2::new(hs, hs),
            j.centre + DVec2::new(-hs, hs),
        ];
        if let Some(path) = polygon(&view, &sq) {
            pm.stroke_path(
                &path,
                &paint(Color::from_rgba8(255, 80, 80, 160)),
                &stroke(1.0),
                Transform::identity(),
                None,
            );
        }
        let label = format!("J{}", j.id);
        let (x, y) = view.px(j.centre);
        text::draw(
            &mut pm,
            &label,
            x - text::width(&label, 1.0) / 2.0,
            y - 4.0,
            1.0,
            Color::from_rgba8(160, 0, 0, 255),
            false,
        );
    }
    for l in town.lights() {
        circle(
            &mut pm,
            &view,
            l.pos,
            4.0,
            Color::from_rgba8(20, 20, 20, 255),
        );
        circle(
            &mut pm,
            &view,
            l.pos,
            2.5,
            Color::from_rgba8(255, 60, 40, 255),
        );
        let (x, y) = view.px(l.pos);
        let (fx, fy) = view.px(l.pos + dir_of(l.yaw) * 3.0);
        let mut pb = PathBuilder::new();
        pb.move_to(x, y);
        pb.line_to(fx, fy);
        if let Some(path) = pb.finish() {
            pm.stroke_path(
                &path,
                &paint(Color::from_rgba8(20, 20, 20, 255)),
                &stroke(1.5),
                Transform::identity(),
                None,
            );
        }
    }

    if let Some((route, caption)) = &opts.route {
        for (a, b, cmd) in route.command_spans() {
            let n = ((b - a) / 0.5).ceil().max(1.0) as usize;
            let pts: Vec<DVec2> = (0..=n)
                .map(|i| route.line.point_at(a + (b - a) * i as f64 / n as f64))
                .collect();
            if let Some(path) = polyline(&view, &pts) {
                pm.stroke_path(
                    &path,
                    &paint(rgb(command_color(cmd))),
                    &stroke((opts.scale * 1.6) as f32),
                    Transform::identity(),
                    None,
                );
            }
        }
        let start = route.line.point_at(0.0);
        let goal = route.line.point_at(route.length());
        for (p, fill) in [
            (start, Color::WHITE),
            (goal, rgb(command_color(Command::ReachGoal))),
        ] {
            circle(&mut pm, &view, p, (opts.scale * 2.5) as f32, Color::BLACK);
            circle(&mut pm, &view, p, (opts.scale * 1.8) as f32, fill);
        }
        let mut y = HEADER_TEXT_Y;
        let fit = ((w as f32 - 20.0) / text::width(caption, 1.0)).clamp(1.0, 2.0);
        text::draw(&mut pm, caption, 10.0, y, fit, Color::BLACK, true);
        y += ROUTE_LABEL_PX;
        for cmd in [
            Command::LaneFollow,
            Command::Left,
            Command::Right,
            Command::Straight,
            Command::ReachGoal,
        ] {
            text::draw(
                &mut pm,
                &format!("## {} ({})", cmd.name(), cmd.code()),
                10.0,
                y,
                1.5,
                rgb(command_color(cmd)),
                true,
            );
            y += LEGEND_LINE_PX;
        }
        debug_assert_eq!(y, LEGEND_END_Y);
    }

    for sp in town.spawn_points().iter().filter(|_| opts.spawn_points) {
        arrow(
            &mut pm,
            &view,
            sp.pos,
            dir_of(sp.yaw),
            2.2,
            Color::from_rgba8(0, 90, 255, 255),
        );
        if opts.spawn_labels {
            let (x, y) = view.px(sp.pos + dir_of(sp.yaw).perp() * -3.5);
            let label = sp.id.to_string();
            text::draw(
                &mut pm,
                &label,
                x - text::width(&label, 1.0) / 2.0,
                y - 4.0,
                1.0,
                Color::from_rgba8(0, 40, 140, 255),
                true,
            );
        }
    }
    text::draw(&mut pm, town.name(), 10.0, 8.0, 2.0, Color::BLACK, true);
    (pm, view)
}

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
