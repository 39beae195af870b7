//! Where the figures stand and where the camera looks from, shared by the GIF and the page.

use mocap_skeleton::joint;
use mocap_skeleton::nalgebra::Vector3;

use crate::track::Track;

/// A fixed camera looking across the first track's direction of travel.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Layout {
    /// Yaw of the camera's right axis.
    pub(crate) yaw: f64,
    /// Where each track is shifted so the figures stand side by side (cm, world): each
    /// starting where the first starts, 90 cm apart across the travel.
    pub(crate) offsets: Vec<Vector3<f64>>,
}

/// Looks from the side of the first track's travel; a clip that stays in place is seen from
/// the front. `tracks` is not empty and no track has no frame.
pub(crate) fn layout(tracks: &[Track]) -> Layout {
    let first = &tracks[0].positions;
    let travel = first[first.len() - 1][joint::HIPS] - first[0][joint::HIPS];
    let across = first[0][joint::LEFT_UP_LEG] - first[0][joint::RIGHT_UP_LEG];
    let forward = if travel.x.hypot(travel.z) > 50.0 {
        Vector3::new(travel.x, 0.0, travel.z).normalize()
    } else {
        Vector3::new(-across.z, 0.0, across.x).normalize()
    };
    let yaw = forward.z.atan2(forward.x);
    let toward_viewer = Vector3::new(-forward.z, 0.0, forward.x);
    let offsets = tracks
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let start = t.positions[0][joint::HIPS];
            let base = first[0][joint::HIPS];
            Vector3::new(base.x - start.x, 0.0, base.z - start.z)
                + toward_viewer * (0.0 - 90.0 * i as f64)
        })
        .collect();
    Layout { yaw, offsets }
}
