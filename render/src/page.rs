//! The page: a self-contained HTML viewer of the tracks (no library, no network).

use mocap_skeleton::{CONTACT_JOINTS, PARENTS};
use serde_json::json;

use crate::error::RenderError;
use crate::layout::layout;
use crate::track::{Track, check_tracks};

const TEMPLATE: &str = include_str!("page.html");

/// The page of `tracks` at `frames` (indices into the 60 fps tracks), played at `fps`: drag
/// to orbit, wheel to zoom, play and pause, a frame slider, foot contacts, a legend naming
/// each figure by its caption. The camera starts far enough back to frame every figure.
pub fn html_page(tracks: &[Track], frames: &[usize], fps: usize) -> Result<String, RenderError> {
    check_tracks(tracks)?;
    let layout = layout(tracks);
    let data = json!({
        "fps": fps,
        "parents": PARENTS.iter().map(|p| p.map_or(-1, |p| p as i64)).collect::<Vec<_>>(),
        "contactJoints": CONTACT_JOINTS,
        "yaw": layout.yaw,
        "tracks": tracks.iter().zip(&layout.offsets).map(|(t, o)| json!({
            "label": t.caption(),
            // x, y, z per joint per frame, in cm to 0.1 mm.
            "positions": frames.iter().map(|&f| {
                let f = f.min(t.positions.len() - 1);
                t.positions[f].iter().flat_map(|p| { let q = p + o; [q.x, q.y, q.z] }).map(|v| (v * 100.0).round() / 100.0).collect::<Vec<f64>>()
            }).collect::<Vec<_>>(),
            "contacts": frames.iter().map(|&f| {
                let c = t.contacts[f.min(t.contacts.len() - 1)];
                c.iter().enumerate().map(|(k, &b)| u8::from(b) << k).sum::<u8>()
            }).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    });
    Ok(TEMPLATE.replace("/*DATA*/null", &data.to_string().replace("</", "<\\/")))
}
