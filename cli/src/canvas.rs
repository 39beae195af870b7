//! A small RGB raster for stick figures: lines, dots, digits. The contact sheet, the GIF
//! renderer and the speed traces draw with it.

pub(crate) const LEFT: [u8; 3] = [40, 90, 200];
pub(crate) const RIGHT: [u8; 3] = [200, 60, 50];
pub(crate) const CENTRE: [u8; 3] = [60, 60, 60];
pub(crate) const CONTACT: [u8; 3] = [30, 160, 60];
pub(crate) const FLOOR: [u8; 3] = [180, 180, 180];

pub(crate) struct Canvas {
    pub(crate) width: usize,
    pub(crate) height: usize,
    /// Row-major RGB.
    pub(crate) pixels: Vec<u8>,
}

impl Canvas {
    /// The picture as PNG bytes.
    pub(crate) fn png(&self) -> anyhow::Result<Vec<u8>> {
        use anyhow::Context;
        let mut bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header().context("PNG header")?;
            writer.write_image_data(&self.pixels).context("PNG data")?;
        }
        Ok(bytes)
    }

    pub(crate) fn new(width: usize, height: usize) -> Canvas {
        Canvas {
            width,
            height,
            pixels: vec![255; width * height * 3],
        }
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

    /// Digits, `.` and spaces in a 3x5 pixel font, scaled by 2.
    pub(crate) fn text(&mut self, x: usize, y: usize, text: &str, colour: [u8; 3]) {
        const GLYPHS: [(char, [u8; 5]); 11] = [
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
            ('.', [0b000, 0b000, 0b000, 0b000, 0b010]),
        ];
        let mut cursor = x;
        for c in text.chars() {
            if let Some((_, rows)) = GLYPHS.iter().find(|(g, _)| *g == c) {
                for (r, bits) in rows.iter().enumerate() {
                    for col in 0..3 {
                        if bits & (0b100 >> col) != 0 {
                            self.dot((cursor + 2 * col) as i64, (y + 2 * r) as i64, 0, colour);
                            self.dot(
                                (cursor + 2 * col + 1) as i64,
                                (y + 2 * r + 1) as i64,
                                0,
                                colour,
                            );
                            self.dot((cursor + 2 * col + 1) as i64, (y + 2 * r) as i64, 0, colour);
                            self.dot((cursor + 2 * col) as i64, (y + 2 * r + 1) as i64, 0, colour);
                        }
                    }
                }
            }
            cursor += 8;
        }
    }
}

/// The colour of the bone ending at canonical joint `joint`: left blue, right red, centre grey.
pub(crate) fn side_colour(joint: usize) -> [u8; 3] {
    match joint {
        1..=4 | 13..=16 => LEFT,
        5..=8 | 17..=20 => RIGHT,
        _ => CENTRE,
    }
}
