//! One clip to draw.

use mocap_skeleton::{Positions, foot_contacts};

use crate::error::RenderError;

/// One clip to draw: canonical joint positions at 60 fps with what to call them.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// What the clip is: its name and the method that made it (`long-legs network`).
    pub label: String,
    /// A second line: the body (`arms 0.80 legs 1.30 spine 1.00`); may be empty.
    pub detail: String,
    /// Canonical joints per frame at 60 fps (cm).
    pub positions: Vec<Positions>,
    /// Foot contacts per frame (left heel, left toe, right heel, right toe).
    pub contacts: Vec<[bool; 4]>,
}

impl Track {
    /// A track of `positions` with their foot contacts found as SPEC.md finds them.
    pub fn new(
        label: impl Into<String>,
        detail: impl Into<String>,
        positions: Vec<Positions>,
    ) -> Track {
        Track {
            label: label.into(),
            detail: detail.into(),
            contacts: foot_contacts(&positions),
            positions,
        }
    }

    /// The label and the detail on one line, as the page's legend shows them.
    pub fn caption(&self) -> String {
        if self.detail.is_empty() {
            self.label.clone()
        } else {
            format!("{} ({})", self.label, self.detail)
        }
    }
}

/// Something to draw: a track, and in each a frame and its contacts.
pub(crate) fn check_tracks(tracks: &[Track]) -> Result<(), RenderError> {
    if tracks.is_empty() {
        return Err(RenderError::Empty("no track"));
    }
    if tracks
        .iter()
        .any(|t| t.positions.is_empty() || t.contacts.len() < t.positions.len())
    {
        return Err(RenderError::Empty(
            "a track with no frame, or fewer contacts than frames",
        ));
    }
    Ok(())
}
