//! Tiny bitmap text (8×8 glyphs) for labels on maps, so no font file is needed.

use font8x8::UnicodeFonts;
use tiny_skia::{Color, Paint, Pixmap, Rect, Transform};

/// Width in pixels of `text` at `scale`.
pub fn width(text: &str, scale: f32) -> f32 {
    text.chars().count() as f32 * 8.0 * scale
}

/// Draws `text` with its top-left corner at (x, y), on a light box for legibility.
pub fn draw(pm: &mut Pixmap, text: &str, x: f32, y: f32, scale: f32, color: Color, boxed: bool) {
    let mut paint = Paint::default();
    if boxed {
        paint.set_color(Color::from_rgba8(255, 255, 255, 200));
        if let Some(r) = Rect::from_xywh(
            x - scale,
            y - scale,
            width(text, scale) + 2.0 * scale,
            10.0 * scale,
        ) {
            pm.fill_rect(r, &paint, Transform::identity(), None);
        }
    }
    paint.set_color(color);
    for (i, ch) in text.chars().enumerate() {
        let Some(glyph) = font8x8::BASIC_FONTS.get(ch) else {
            continue;
        };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    let gx = x + (i as f32 * 8.0 + col as f32) * scale;
                    let gy = y + row as f32 * scale;
                    if let Some(r) = Rect::from_xywh(gx, gy, scale, scale) {
                        pm.fill_rect(r, &paint, Transform::identity(), None);
                    }
                }
            }
        }
    }
}
