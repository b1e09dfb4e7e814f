//! Tiny bitmap text (8×8 glyphs) for labels on maps, so no font file is needed.

use font8x8::UnicodeFonts;
use tiny_skia::{Color, Paint, Pixmap, Rect, Transform};

/// Width in pixels of `text` at `scale`.
pub fn width(text: &str, scale: f32) -> f32 {
    span(drawable(text).chars().count(), scale)
}

/// Width in pixels of `n` glyphs at `scale`.
fn span(n: usize, scale: f32) -> f32 {
    n as f32 * 8.0 * scale
}

/// `text` in the characters the 8×8 fonts have: the typographic symbols
/// our captions use (arrows, ≈, dashes, ×, …) become their ASCII spelling,
/// so a caption never shows a gap or a wrong glyph.
pub fn drawable(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '→' => out.push_str("->"),
            '←' => out.push_str("<-"),
            '≈' | '∼' => out.push('~'),
            '−' | '–' | '—' => out.push('-'),
            '×' => out.push('x'),
            '…' => out.push_str("..."),
            '≤' => out.push_str("<="),
            '≥' => out.push_str(">="),
            '·' => out.push('.'),
            c => out.push(c),
        }
    }
    out
}

/// The 8×8 glyph of `ch`: ASCII, then Latin-1 (°, é, …).
fn glyph(ch: char) -> Option<[u8; 8]> {
    font8x8::BASIC_FONTS
        .get(ch)
        .or_else(|| font8x8::LATIN_FONTS.get(ch))
}

/// Draws `text` with its top-left corner at (x, y), on a light box for legibility.
pub fn draw(pm: &mut Pixmap, text: &str, x: f32, y: f32, scale: f32, color: Color, boxed: bool) {
    let text = drawable(text);
    let mut paint = Paint::default();
    if boxed {
        paint.set_color(Color::from_rgba8(255, 255, 255, 200));
        if let Some(r) = Rect::from_xywh(
            x - scale,
            y - scale,
            span(text.chars().count(), scale) + 2.0 * scale,
            10.0 * scale,
        ) {
            pm.fill_rect(r, &paint, Transform::identity(), None);
        }
    }
    paint.set_color(color);
    for (i, ch) in text.chars().enumerate() {
        let Some(glyph) = glyph(ch) else {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Dark pixels of `text` drawn alone on white.
    fn inked(text: &str) -> usize {
        let mut pm = Pixmap::new(200, 20).unwrap();
        pm.fill(Color::WHITE);
        draw(&mut pm, text, 2.0, 2.0, 1.0, Color::BLACK, false);
        pm.pixels().iter().filter(|p| p.red() < 128).count()
    }

    #[test]
    fn caption_symbols_are_drawn_as_their_ascii_spelling() {
        assert_eq!(
            drawable("105 → 29, ≈ 3 km, 2×, −1 – 2 …"),
            "105 -> 29, ~ 3 km, 2x, -1 - 2 ..."
        );
        assert_eq!(width("a→b", 1.0), width("a->b", 1.0));
        assert_eq!(inked("≈"), inked("~"));
        assert!(inked("→") > 0);
    }

    #[test]
    fn latin_glyphs_come_from_the_latin_font() {
        assert!(inked("°") > 0, "the degree sign has a glyph");
        assert!(inked("é") > 0);
    }
}
