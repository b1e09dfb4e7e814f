//! Routes drawn on a town's map in one colour each, over the base map:
//! for pictures that say something per route (`bench compare --maps`:
//! which driver is ahead where), where the base map's route overlay
//! colours a single route by its commands.

use tiny_skia::{Color, Transform};

use super::{Canvas, circle, paint, polyline, rgb, stroke};
use crate::route::Route;
use crate::town::Rgb;

impl Canvas {
    /// Draws `route` as a line `width` metres wide in `color`. Its ends
    /// ([`Canvas::route_ends`]) are apart so that, with many routes on one
    /// map, every line can be drawn before any end and none is covered.
    pub fn route_line(&mut self, route: &Route, color: Rgb, width: f64) {
        let (pm, view) = (&mut self.pm, &self.view);
        if let Some(path) = polyline(view, route.line.points()) {
            pm.stroke_path(
                &path,
                &paint(rgb(color)),
                &stroke((view.k * width) as f32),
                Transform::identity(),
                None,
            );
        }
    }

    /// Draws `route`'s start as a white dot and its goal as a dot in
    /// `color`, each ringed in black, sized for a line `width` metres wide.
    pub fn route_ends(&mut self, route: &Route, color: Rgb, width: f64) {
        let (pm, view) = (&mut self.pm, &self.view);
        let r = (view.k * width.max(1.0)) as f32;
        let ends = [
            (route.line.point_at(0.0), Color::WHITE),
            (route.line.point_at(route.length()), rgb(color)),
        ];
        for (p, fill) in ends {
            circle(pm, view, p, r * 1.4, Color::BLACK);
            circle(pm, view, p, r, fill);
        }
    }

    /// Writes a legend where [`Canvas::caption`] would: black lines, then
    /// coloured ones, each shrunk to fit the picture's width. The map
    /// must leave room for them ([`super::MapOptions::legend_lines`]).
    pub fn legend(&mut self, black: &[String], colored: &[(String, Rgb)]) {
        let w = self.pm.width() as f32;
        let mut y = self.caption_y;
        let lines = black
            .iter()
            .map(|t| (t, Color::BLACK))
            .chain(colored.iter().map(|(t, c)| (t, rgb(*c))));
        for (text, color) in lines {
            let fit = ((w - 20.0) / super::text::width(text, 1.0)).clamp(0.75, 1.5);
            super::text::draw(&mut self.pm, text, 10.0, y, fit, color, true);
            y += super::LEGEND_LINE_PX;
        }
    }
}
