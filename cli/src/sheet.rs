//! A PNG contact sheet of one window: the source and three bodies as stick figures, side by
//! side, so a person can see what the augmentation did.

use std::path::Path;

use anyhow::Context;
use mocap_dataset::ClipWindows;
use mocap_skeleton::{CONTACT_JOINTS, PARENTS, Positions, positions_from_features};

use crate::canvas::{CENTRE, CONTACT, Canvas, FLOOR, RIGHT, side_colour};
use crate::output::write_output;

const CELL_WIDTH: usize = 170;
const CELL_HEIGHT: usize = 300;
const LABEL_HEIGHT: usize = 14;
/// Pixels per centimetre: a body with 1.8 times the legs still fits its cell.
const SCALE: f64 = 1.15;
/// Frames of the window drawn, one column each.
const COLUMNS: usize = 6;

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
    write_output(path, &canvas.png()?, force).with_context(|| format!("contact sheet of {name}"))
}
