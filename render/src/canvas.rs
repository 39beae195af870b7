//! A small RGB raster for stick figures: lines, dots, and text in a 3x5 pixel font.

use crate::error::RenderError;

/// The left side's colour.
pub(crate) const LEFT: [u8; 3] = [40, 90, 200];
/// The right side's colour.
pub(crate) const RIGHT: [u8; 3] = [200, 60, 50];
/// The centre's colour, and text's.
pub(crate) const CENTRE: [u8; 3] = [60, 60, 60];
/// A foot in contact.
pub(crate) const CONTACT: [u8; 3] = [30, 160, 60];
/// The floor's marks.
pub(crate) const FLOOR: [u8; 3] = [180, 180, 180];

/// Pixels a character of [`Canvas::text`] advances.
pub(crate) const CHAR_WIDTH: usize = 8;

/// Row-major RGB pixels, white to start.
#[derive(Debug, Clone)]
pub(crate) struct Canvas {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) pixels: Vec<u8>,
}

/// The 3x5 glyphs, a row of three bits each, left bit first. Letters are drawn in capitals.
const GLYPHS: [(char, [u8; 5]); 48] = [
    ('0', [0b111, 0b101, 0b101, 0b101, 0b111]),
    ('1', [0b010, 0b110, 0b010, 0b010, 0b111]),
    ('2', [0b111, 0b001, 0b111, 0b100, 0b111]),
    ('3', [0b111, 0b001, 0b111, 0b001, 0b111]),
    ('4', [0b101, 0b101, 0b111, 0b001, 0b001]),
    ('5', [0b111, 0b100, 0b111, 0b001, 0b111]),
    ('6', [0b111, 0b100, 0b111, 0b101, 0b111]),
    ('7', [0b111, 0b001, 0b010, 0b010, 0b010]),
    ('8', [0b111, 0b101, 0b111, 0b101, 0b111]),
    ('9', [0b111, 0b101, 0b111, 0b001, 0b111]),
    ('A', [0b010, 0b101, 0b111, 0b101, 0b101]),
    ('B', [0b110, 0b101, 0b110, 0b101, 0b110]),
    ('C', [0b011, 0b100, 0b100, 0b100, 0b011]),
    ('D', [0b110, 0b101, 0b101, 0b101, 0b110]),
    ('E', [0b111, 0b100, 0b110, 0b100, 0b111]),
    ('F', [0b111, 0b100, 0b110, 0b100, 0b100]),
    ('G', [0b011, 0b100, 0b101, 0b101, 0b011]),
    ('H', [0b101, 0b101, 0b111, 0b101, 0b101]),
    ('I', [0b111, 0b010, 0b010, 0b010, 0b111]),
    ('J', [0b001, 0b001, 0b001, 0b101, 0b010]),
    ('K', [0b101, 0b101, 0b110, 0b101, 0b101]),
    ('L', [0b100, 0b100, 0b100, 0b100, 0b111]),
    ('M', [0b101, 0b111, 0b111, 0b101, 0b101]),
    ('N', [0b110, 0b101, 0b101, 0b101, 0b101]),
    ('O', [0b010, 0b101, 0b101, 0b101, 0b010]),
    ('P', [0b110, 0b101, 0b110, 0b100, 0b100]),
    ('Q', [0b010, 0b101, 0b101, 0b110, 0b011]),
    ('R', [0b110, 0b101, 0b110, 0b101, 0b101]),
    ('S', [0b011, 0b100, 0b010, 0b001, 0b110]),
    ('T', [0b111, 0b010, 0b010, 0b010, 0b010]),
    ('U', [0b101, 0b101, 0b101, 0b101, 0b111]),
    ('V', [0b101, 0b101, 0b101, 0b101, 0b010]),
    ('W', [0b101, 0b101, 0b111, 0b111, 0b101]),
    ('X', [0b101, 0b101, 0b010, 0b101, 0b101]),
    ('Y', [0b101, 0b101, 0b010, 0b010, 0b010]),
    ('Z', [0b111, 0b001, 0b010, 0b100, 0b111]),
    ('.', [0b000, 0b000, 0b000, 0b000, 0b010]),
    (',', [0b000, 0b000, 0b000, 0b010, 0b100]),
    (':', [0b000, 0b010, 0b000, 0b010, 0b000]),
    ('-', [0b000, 0b000, 0b111, 0b000, 0b000]),
    ('+', [0b000, 0b010, 0b111, 0b010, 0b000]),
    ('=', [0b000, 0b111, 0b000, 0b111, 0b000]),
    ('_', [0b000, 0b000, 0b000, 0b000, 0b111]),
    ('/', [0b001, 0b001, 0b010, 0b100, 0b100]),
    ('(', [0b001, 0b010, 0b010, 0b010, 0b001]),
    (')', [0b100, 0b010, 0b010, 0b010, 0b100]),
    ('%', [0b101, 0b001, 0b010, 0b100, 0b101]),
    ('?', [0b110, 0b001, 0b010, 0b000, 0b010]),
];

impl Canvas {
    pub(crate) fn new(width: usize, height: usize) -> Canvas {
        Canvas {
            width,
            height,
            pixels: vec![255; width * height * 3],
        }
    }

    /// The picture as PNG bytes.
    pub(crate) fn png(&self) -> Result<Vec<u8>, RenderError> {
        let failed = |e: png::EncodingError| RenderError::Png(e.to_string());
        let mut bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header().map_err(failed)?;
            writer.write_image_data(&self.pixels).map_err(failed)?;
        }
        Ok(bytes)
    }

    pub(crate) fn dot(&mut self, x: i64, y: i64, radius: i64, colour: [u8; 3]) {
        for dy in -radius..=radius {
            for dx in -radius..=radius {
                let (px, py) = (x + dx, y + dy);
                if px >= 0 && py >= 0 && (px as usize) < self.width && (py as usize) < self.height {
                    let i = (py as usize * self.width + px as usize) * 3;
                    self.pixels[i..i + 3].copy_from_slice(&colour);
                }
            }
        }
    }

    pub(crate) fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), colour: [u8; 3]) {
        let steps = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            self.dot(
                (x0 + (x1 - x0) * t).round() as i64,
                (y0 + (y1 - y0) * t).round() as i64,
                1,
                colour,
            );
        }
    }

    /// `text` from (x, y), its top left, in the 3x5 font scaled by 2 ([`CHAR_WIDTH`] a
    /// character); letters in capitals, characters the font lacks as spaces.
    pub(crate) fn text(&mut self, x: usize, y: usize, text: &str, colour: [u8; 3]) {
        let mut cursor = x;
        for c in text.chars().map(|c| c.to_ascii_uppercase()) {
            if let Some((_, rows)) = GLYPHS.iter().find(|(g, _)| *g == c) {
                for (r, bits) in rows.iter().enumerate() {
                    for col in 0..3 {
                        if bits & (0b100 >> col) != 0 {
                            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                                let (px, py) = (cursor + 2 * col + dx, y + 2 * r + dy);
                                self.dot(px as i64, py as i64, 0, colour);
                            }
                        }
                    }
                }
            }
            cursor += CHAR_WIDTH;
        }
    }
}

/// `text` cut to at most `chars` characters, an ellipsis of dots where it was cut.
pub(crate) fn fitted(text: &str, chars: usize) -> String {
    if text.chars().count() <= chars {
        return text.to_string();
    }
    let kept: String = text.chars().take(chars.saturating_sub(2)).collect();
    kept + ".."
}

/// The colour of the bone ending at canonical joint `joint`: left blue, right red, centre grey.
pub(crate) fn side_colour(joint: usize) -> [u8; 3] {
    match joint {
        1..=4 | 13..=16 => LEFT,
        5..=8 | 17..=20 => RIGHT,
        _ => CENTRE,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_glyph_is_its_own_and_text_lands_where_it_is_put() {
        // No two characters share a bitmap, so every label reads as written.
        for (i, (a, rows)) in GLYPHS.iter().enumerate() {
            for (b, other) in &GLYPHS[i + 1..] {
                assert!(rows != other, "{a} and {b} draw alike");
            }
        }
        let mut canvas = Canvas::new(40, 12);
        canvas.text(2, 1, "l1", CENTRE);
        let inked = |x: usize, y: usize| canvas.pixels[(y * 40 + x) * 3] != 255;
        // `L`: its left column down five rows (10 pixels), its foot three columns wide.
        assert!((1..11).all(|y| inked(2, y) && inked(3, y)));
        assert!((2..8).all(|x| inked(x, 9)));
        assert!(!inked(6, 2));
        // Nothing outside the two characters' 16 columns.
        assert!((0..12).all(|y| (18..40).all(|x| !inked(x, y))));
        assert_eq!(fitted("long-legs-short-arms", 10), "long-leg..");
        assert_eq!(fitted("walk", 10), "walk");
    }
}
