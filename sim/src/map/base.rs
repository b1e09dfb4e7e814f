//! The town's base map: everything [`super::Canvas`] starts from, drawn
//! once, layer by layer from the ground up (later layers paint over
//! earlier ones, so the order of the calls in [`base`] is the picture).

use glam::DVec2;
use tiny_skia::{Color, FillRule, PathBuilder, Pixmap, Transform};

use super::{
    HEADER_TEXT_Y, LEGEND_END_Y, LEGEND_LINE_PX, MapOptions, ROUTE_LABEL_PX, View, arrow, circle,
    command_color, paint, polygon, polyline, rgb, stroke, text,
};
use crate::geom::dir_of;
use crate::route::{Command, Route};
use crate::town::{LaneKind, Surface, Town};

/// The town's map without moving things: a blank picture sized to the
/// town, then each layer in turn, bottom first, and the town's name on top.
pub(super) fn base(town: &Town, opts: &MapOptions) -> (Pixmap, View) {
    let (mut pm, view) = frame(town, opts);
    draw_ground(&mut pm, &view, town, opts);
    draw_scenery(&mut pm, &view, town, opts);
    draw_lanes(&mut pm, &view, town);
    draw_junctions(&mut pm, &view, town);
    draw_lights(&mut pm, &view, town);
    if let Some((route, caption)) = &opts.route {
        draw_route(&mut pm, &view, route, opts);
        draw_legend(&mut pm, caption);
    }
    draw_spawn_points(&mut pm, &view, town, opts);
    text::draw(&mut pm, town.name(), 10.0, 8.0, 2.0, Color::BLACK, true);
    (pm, view)
}

/// The blank picture and the view onto it: big enough for everything the
/// town holds, buildings' corners included, plus a band on top for the
/// title (and the route's label and legend when there is a route, and
/// `legend_lines` more for a legend of the caller's).
fn frame(town: &Town, opts: &MapOptions) -> (Pixmap, View) {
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
    hi.y += opts.header_px() / opts.scale;
    let view = View {
        lo,
        hi,
        k: opts.scale,
        off: (0.0, 0.0),
    };
    let (w, h) = (
        ((hi.x - lo.x) * opts.scale).ceil() as u32,
        ((hi.y - lo.y) * opts.scale).ceil() as u32,
    );
    let pm = Pixmap::new(w, h).expect("map size is positive");
    (pm, view)
}

/// The surfaces, one query per pixel: lanes in asphalt, junctions a little
/// lighter, sidewalks and ground in the style's colours. Every pixel is
/// written, so the layers above need no background.
fn draw_ground(pm: &mut Pixmap, view: &View, town: &Town, opts: &MapOptions) {
    let style = &town.scenery().style;
    // The same corners and size `frame` gave the view and the picture.
    let (lo, hi) = (view.lo, view.hi);
    let (w, h) = (pm.width(), pm.height());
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
}

/// Buildings (roof filled, facade outlined), fences, tree crowns and poles,
/// in that order, on the ground and under the lanes.
fn draw_scenery(pm: &mut Pixmap, view: &View, town: &Town, opts: &MapOptions) {
    let sc = town.scenery();
    for b in &sc.buildings {
        let fp = crate::geom::OrientedBox {
            centre: b.centre,
            yaw: b.yaw,
            half_extents: b.size / 2.0,
        };
        if let Some(path) = polygon(view, &fp.corners()) {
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
        if let Some(path) = polyline(view, &[f.from, f.to]) {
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
            pm,
            view,
            t.pos,
            (t.crown * opts.scale) as f32,
            rgb(sc.style.foliage[t.foliage as usize]),
        );
    }
    for p in &sc.poles {
        circle(pm, view, p.pos, 1.5, Color::from_rgba8(60, 60, 60, 255));
    }
}

/// Lanes: road lanes with direction arrows, connectors thin.
fn draw_lanes(pm: &mut Pixmap, view: &View, town: &Town) {
    let lane_c = Color::from_rgba8(255, 255, 255, 110);
    let conn_c = Color::from_rgba8(255, 230, 120, 90);
    for l in town.lanes() {
        let road = matches!(l.kind, LaneKind::Road { .. });
        if let Some(path) = polyline(view, &l.points) {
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
                    pm,
                    view,
                    l.line.point_at(s),
                    l.line.direction_at(s),
                    1.6,
                    Color::from_rgba8(255, 255, 255, 200),
                );
                s += 25.0;
            }
        }
    }
}

/// Each junction's square outlined, with its id ("J3") at its centre.
fn draw_junctions(pm: &mut Pixmap, view: &View, town: &Town) {
    for j in town.junctions() {
        let hs = j.half_size;
        let sq = [
            j.centre + DVec2::new(-hs, -hs),
            j.centre + DVec2::new(hs, -hs),
            j.centre + DVec2::new(hs, hs),
            j.centre + DVec2::new(-hs, hs),
        ];
        if let Some(path) = polygon(view, &sq) {
            pm.stroke_path(
                &path,
                &paint(Color::from_rgba8(255, 80, 80, 160)),
                &stroke(1.0),
                Transform::identity(),
                None,
            );
        }
        let label = format!("J{}", j.id);
        let color = Color::from_rgba8(160, 0, 0, 255);
        centred_label(pm, &label, view.px(j.centre), color, false);
    }
}

/// Each traffic light as a red dot in a dark ring, with a short stroke
/// showing which way it faces.
fn draw_lights(pm: &mut Pixmap, view: &View, town: &Town) {
    for l in town.lights() {
        circle(pm, view, l.pos, 4.0, Color::from_rgba8(20, 20, 20, 255));
        circle(pm, view, l.pos, 2.5, Color::from_rgba8(255, 60, 40, 255));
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
}

/// The route, each span in its command's colour, with its start (white)
/// and goal (the goal's colour) marked.
fn draw_route(pm: &mut Pixmap, view: &View, route: &Route, opts: &MapOptions) {
    for (a, b, cmd) in route.command_spans() {
        let n = ((b - a) / 0.5).ceil().max(1.0) as usize;
        let pts: Vec<DVec2> = (0..=n)
            .map(|i| route.line.point_at(a + (b - a) * i as f64 / n as f64))
            .collect();
        if let Some(path) = polyline(view, &pts) {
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
        circle(pm, view, p, (opts.scale * 2.5) as f32, Color::BLACK);
        circle(pm, view, p, (opts.scale * 1.8) as f32, fill);
    }
}

/// The route's caption, fitted to the picture's width, and under it the
/// legend, one line per command, ending at [`LEGEND_END_Y`] where
/// [`super::Canvas::caption`] writes.
fn draw_legend(pm: &mut Pixmap, caption: &str) {
    // The picture's width as `frame` made it.
    let w = pm.width();
    let mut y = HEADER_TEXT_Y;
    let fit = ((w as f32 - 20.0) / text::width(caption, 1.0)).clamp(1.0, 2.0);
    text::draw(pm, caption, 10.0, y, fit, Color::BLACK, true);
    y += ROUTE_LABEL_PX;
    for cmd in [
        Command::LaneFollow,
        Command::Left,
        Command::Right,
        Command::Straight,
        Command::ReachGoal,
    ] {
        text::draw(
            pm,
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

/// Spawn points as arrows, each labelled with its number beside it, when
/// the options ask for them.
fn draw_spawn_points(pm: &mut Pixmap, view: &View, town: &Town, opts: &MapOptions) {
    for sp in town.spawn_points().iter().filter(|_| opts.spawn_points) {
        arrow(
            pm,
            view,
            sp.pos,
            dir_of(sp.yaw),
            2.2,
            Color::from_rgba8(0, 90, 255, 255),
        );
        if opts.spawn_labels {
            let at = view.px(sp.pos + dir_of(sp.yaw).perp() * -3.5);
            let color = Color::from_rgba8(0, 40, 140, 255);
            centred_label(pm, &sp.id.to_string(), at, color, true);
        }
    }
}

/// Draws `label` at scale 1 centred on the pixel `(x, y)` (junction ids,
/// spawn-point numbers), boxed when `boxed`.
fn centred_label(pm: &mut Pixmap, label: &str, (x, y): (f32, f32), color: Color, boxed: bool) {
    text::draw(
        pm,
        label,
        x - text::width(label, 1.0) / 2.0,
        y - 4.0,
        1.0,
        color,
        boxed,
    );
}
