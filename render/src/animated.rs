//! The animated GIF: a panel per track, side by side.

use mocap_skeleton::nalgebra::{Rotation3, Vector3};
use mocap_skeleton::{CONTACT_JOINTS, PARENTS, joint};

use crate::canvas::{CENTRE, CHAR_WIDTH, CONTACT, Canvas, FLOOR, LEFT, RIGHT, fitted, side_colour};
use crate::error::RenderError;
use crate::layout::layout;
use crate::track::{Track, check_tracks};

/// Pixels of one figure's panel.
pub(crate) const PANEL_WIDTH: usize = 320;
/// Pixels of the picture's height.
pub(crate) const GIF_HEIGHT: usize = 360;
/// Pixels per centimetre: a body with 1.8 times the legs and spine still fits.
const GIF_SCALE: f64 = 1.05;
/// Camera elevation, radians.
const TILT: f64 = 0.25;

/// The GIF of `tracks` at `frames` (indices into the 60 fps tracks; a shorter track holds its
/// last frame), `fps` frames a second. Each panel is labelled with its track's label and
/// detail; its camera follows the figure's hips from the side of the first track's travel,
/// so that strides and planted feet read at a glance (the floor marks, every 50 cm, scroll
/// under a figure that travels). The time runs at the bottom right.
pub fn gif_bytes(tracks: &[Track], frames: &[usize], fps: usize) -> Result<Vec<u8>, RenderError> {
    check_tracks(tracks)?;
    let palette_colours: [[u8; 3]; 7] = [
        [255, 255, 255],
        FLOOR,
        CENTRE,
        LEFT,
        RIGHT,
        CONTACT,
        [0, 0, 0],
    ];
    let palette: Vec<u8> = palette_colours.iter().flatten().copied().collect();
    let width = PANEL_WIDTH * tracks.len();
    let to_camera = Rotation3::from_axis_angle(&Vector3::y_axis(), layout(tracks).yaw);
    let failed = |e: gif::EncodingError| RenderError::Gif(e.to_string());
    let label_chars = (PANEL_WIDTH - 16) / CHAR_WIDTH;
    let mut bytes = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut bytes, width as u16, GIF_HEIGHT as u16, &palette)
            .map_err(failed)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(failed)?;
        for &t in frames {
            let mut canvas = Canvas::new(width, GIF_HEIGHT);
            for (panel, track) in tracks.iter().enumerate() {
                let f = t.min(track.positions.len() - 1);
                let hips = track.positions[f][joint::HIPS];
                let left = (panel * PANEL_WIDTH) as f64;
                let project = |p: Vector3<f64>| {
                    let q = to_camera * Vector3::new(p.x - hips.x, p.y, p.z - hips.z);
                    let up = q.y * TILT.cos() + q.z * TILT.sin();
                    (
                        left + PANEL_WIDTH as f64 / 2.0 + q.x * GIF_SCALE,
                        GIF_HEIGHT as f64 - 30.0 - up * GIF_SCALE,
                    )
                };
                // Floor marks every 50 cm along the view, fixed to the floor.
                let along = (to_camera * Vector3::new(hips.x, 0.0, hips.z)).x;
                for k in -4..=4 {
                    let x = (along / 50.0).round() * 50.0 + 50.0 * k as f64 - along;
                    let a = to_camera.inverse() * Vector3::new(x, 0.0, -60.0)
                        + Vector3::new(hips.x, 0.0, hips.z);
                    let b = to_camera.inverse() * Vector3::new(x, 0.0, 60.0)
                        + Vector3::new(hips.x, 0.0, hips.z);
                    let (pa, pb) = (project(a), project(b));
                    if pa.0.min(pb.0) > left + 2.0
                        && pa.0.max(pb.0) < left + PANEL_WIDTH as f64 - 2.0
                    {
                        canvas.line(pa, pb, FLOOR);
                    }
                }
                let pose = &track.positions[f];
                for j in 1..pose.len() {
                    let parent = PARENTS[j].expect("only the root has none");
                    canvas.line(project(pose[parent]), project(pose[j]), side_colour(j));
                }
                for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
                    if track.contacts[f][k] {
                        let (x, y) = project(pose[j]);
                        canvas.dot(x.round() as i64, y.round() as i64, 3, CONTACT);
                    }
                }
                let x = panel * PANEL_WIDTH + 8;
                canvas.text(x, 8, &fitted(&track.label, label_chars), CENTRE);
                canvas.text(x, 22, &fitted(&track.detail, label_chars), CENTRE);
                if panel > 0 {
                    canvas.line((left, 0.0), (left, GIF_HEIGHT as f64), FLOOR);
                }
            }
            let time = format!("{:.2}", t as f64 / 60.0);
            canvas.text(
                width - 8 - CHAR_WIDTH * time.len(),
                GIF_HEIGHT - 16,
                &time,
                CENTRE,
            );
            let indices: Vec<u8> = canvas
                .pixels
                .chunks_exact(3)
                .map(|rgb| palette_colours.iter().position(|c| c == rgb).unwrap_or(6) as u8)
                .collect();
            let mut frame =
                gif::Frame::from_indexed_pixels(width as u16, GIF_HEIGHT as u16, indices, None);
            frame.delay = (100 / fps.max(1)) as u16;
            encoder.write_frame(&frame).map_err(failed)?;
        }
    }
    Ok(bytes)
}
