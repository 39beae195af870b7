//! A PNG contact sheet of one window: the source and three bodies as stick figures, side by
//! side, so a person can see what the augmentation did.

use std::path::Path;

use anyhow::Context;
use mocap_dataset::ClipWindows;
use mocap_skeleton::{CONTACT_JOINTS, PARENTS, Positions, positions_from_features};

use crate::output::write_output;

const CELL_WIDTH: usize = 170;
const CELL_HEIGHT: usize = 300;
const LABEL_HEIGHT: usize = 14;
/// Pixels per centimetre: a body with 1.8 times the legs still fits its cell.
const SCALE: f64 = 1.15;
/// Frames of the window drawn, one column each.
const COLUMNS: usize = 6;

const LEFT: [u8; 3] = [40, 90, 200];
const RIGHT: [u8; 3] = [200, 60, 50];
const CENTRE: [u8; 3] = [60, 60, 60];
const CONTACT: [u8; 3] = [30, 160, 60];
const FLOOR: [u8; 3] = [180, 180, 180];

struct Canvas {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
}

impl Canvas {
    fn new(width: usize, height: usize) -> Canvas {
        Canvas {
            width,
            height,
            pixels: vec![255; width * height * 3],
        }
    }

    fn dot(&mut self, x: i64, y: i64, radius: i64, colour: [u8; 3]) {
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

    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), colour: [u8; 3]) {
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
    fn text(&mut self, x: usize, y: usize, text: &str, colour: [u8; 3]) {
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

fn side_colour(joint: usize) -> [u8; 3] {
    match joint {
        1..=4 | 13..=16 => LEFT,
        5..=8 | 17..=20 => RIGHT,
        _ => CENTRE,
    }
}

/// Draws one pose in the cell at (column, row): side view, forward (+Z) to the right, the
/// hips centred horizontally, the floor at the bottom.
fn draw_pose(
    canvas: &mut Canvas,
    column: usize,
    row: usize,
    pose: &Positions,
    contacts: [bool; 4],
) {
    let left = (column * CELL_WIDTH) as f64;
    let floor = (row * (CELL_HEIGHT + LABEL_HEIGHT) + LABEL_HEIGHT + CELL_HEIGHT - 12) as f64;
    let centre_z = pose[0].z;
    let to_pixel = |p: &mocap_skeleton::nalgebra::Vector3<f64>| {
        (
            left + CELL_WIDTH as f64 / 2.0 + (p.z - centre_z) * SCALE,
            floor - p.y * SCALE,
        )
    };
    canvas.line(
        (left + 10.0, floor),
        (left + CELL_WIDTH as f64 - 10.0, floor),
        FLOOR,
    );
    // Right side first, so the left (nearer the viewer looking from +X) is drawn on top.
    let mut order: Vec<usize> = (1..pose.len()).collect();
    order.sort_by_key(|&j| match side_colour(j) {
        RIGHT => 0,
        CENTRE => 1,
        _ => 2,
    });
    for j in order {
        let parent = PARENTS[j].expect("only Hips is a root");
        canvas.line(to_pixel(&pose[parent]), to_pixel(&pose[j]), side_colour(j));
    }
    for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
        if contacts[k] {
            let (x, y) = to_pixel(&pose[j]);
            canvas.dot(x.round() as i64, y.round() as i64, 3, CONTACT);
        }
    }
}

/// Writes the sheet of `windows`' first window: rows are the source (on the reference body)
/// and three bodies; columns are frames spread over the window. Each row is labelled with its
/// ratios (arms, legs, spine); green dots mark the source's foot contacts.
pub(crate) fn write_contact_sheet(
    path: &Path,
    name: &str,
    windows: &ClipWindows,
    force: bool,
) -> anyhow::Result<()> {
    let start = *windows.starts.first().context("the clip has no window")?;
    let range = start..start + windows.window;
    // Bodies that differ in every group, taken from the training set when present.
    let wanted = [[0.8, 1.8, 0.8], [1.8, 0.8, 1.3], [1.3, 1.3, 1.8]];
    let mut rows: Vec<(String, Vec<Positions>)> = vec![(
        "1.0 1.0 1.0".to_string(),
        positions_from_features(&windows.x[range.clone()]).0,
    )];
    for want in wanted {
        let found = windows
            .ratios
            .iter()
            .position(|r| {
                (r[0] - want[0]).abs() < 1e-9
                    && (r[2] - want[1]).abs() < 1e-9
                    && (r[4] - want[2]).abs() < 1e-9
            })
            .unwrap_or(rows.len().min(windows.ratios.len() - 1));
        let r = windows.ratios[found];
        rows.push((
            format!("{:.1} {:.1} {:.1}", r[0], r[2], r[4]),
            positions_from_features(&windows.y[found][range.clone()]).0,
        ));
    }
    let mut canvas = Canvas::new(
        COLUMNS * CELL_WIDTH,
        rows.len() * (CELL_HEIGHT + LABEL_HEIGHT),
    );
    for (r, (label, poses)) in rows.iter().enumerate() {
        canvas.text(6, r * (CELL_HEIGHT + LABEL_HEIGHT) + 2, label, CENTRE);
        for c in 0..COLUMNS {
            let t = c * (windows.window - 1) / (COLUMNS - 1);
            draw_pose(&mut canvas, c, r, &poses[t], windows.contacts[start + t]);
        }
    }
    let mut bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut bytes, canvas.width as u32, canvas.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().context("PNG header")?;
        writer
            .write_image_data(&canvas.pixels)
            .context("PNG data")?;
    }
    write_output(path, &bytes, force).with_context(|| format!("contact sheet of {name}"))
}
