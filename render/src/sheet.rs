//! A contact sheet: rows of poses as stick figures seen from the side, for a person to see
//! what an augmentation did.

use mocap_skeleton::nalgebra::Vector3;
use mocap_skeleton::{CONTACT_JOINTS, PARENTS, Positions};

use crate::canvas::{CENTRE, CONTACT, Canvas, FLOOR, RIGHT, side_colour};
use crate::error::RenderError;

const CELL_WIDTH: usize = 170;
const CELL_HEIGHT: usize = 300;
const LABEL_HEIGHT: usize = 14;
/// Pixels per centimetre: a body with 1.8 times the legs still fits its cell.
const SCALE: f64 = 1.15;
/// Frames drawn of each row, one column each.
pub const SHEET_COLUMNS: usize = 6;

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
    let to_pixel = |p: &Vector3<f64>| {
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

/// A PNG of `rows`, each a label and its poses, [`SHEET_COLUMNS`] of them drawn evenly from
/// first to last; green dots mark `contacts` (one per pose of the longest row).
pub fn contact_sheet_png(
    rows: &[(String, Vec<Positions>)],
    contacts: &[[bool; 4]],
) -> Result<Vec<u8>, RenderError> {
    let frames = rows.iter().map(|(_, poses)| poses.len()).min().unwrap_or(0);
    if frames == 0 {
        return Err(RenderError::Empty("a contact sheet of no pose"));
    }
    let mut canvas = Canvas::new(
        SHEET_COLUMNS * CELL_WIDTH,
        rows.len() * (CELL_HEIGHT + LABEL_HEIGHT),
    );
    for (r, (label, poses)) in rows.iter().enumerate() {
        canvas.text(6, r * (CELL_HEIGHT + LABEL_HEIGHT) + 2, label, CENTRE);
        for c in 0..SHEET_COLUMNS {
            let t = c * (frames - 1) / (SHEET_COLUMNS - 1);
            let held = contacts.get(t).copied().unwrap_or([false; 4]);
            draw_pose(&mut canvas, c, r, &poses[t], held);
        }
    }
    canvas.png()
}
