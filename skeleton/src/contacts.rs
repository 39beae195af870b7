//! Foot contacts: Holden's rule, in centimetres at 60 fps.

use crate::canonical::joint;
use crate::features::Positions;

/// The four contact points, in the order of a frame's flags: left heel (LeftFoot), left toe,
/// right heel (RightFoot), right toe.
pub const CONTACT_JOINTS: [usize; 4] = [
    joint::LEFT_FOOT,
    joint::LEFT_TOE,
    joint::RIGHT_FOOT,
    joint::RIGHT_TOE,
];

/// Names of the contact points, for display.
pub const CONTACT_NAMES: [&str; 4] = ["left heel", "left toe", "right heel", "right toe"];

/// Holden's CMU units (1/0.45 inch) in cm.
const CMU_UNIT_CM: f64 = 5.6444;
/// A foot is still when it moves less than this from one frame to the next (cm per frame at
/// 60 fps): Holden's squared-displacement threshold 0.05 in CMU units, sqrt(0.05) x 5.6444.
pub const CONTACT_STEP_CM: f64 = 1.262_126_2;
/// Heights above the floor under which heel and toe can touch it (cm): Holden's 3 and 2 CMU
/// units.
pub const CONTACT_HEIGHT_CM: [f64; 2] = [3.0 * CMU_UNIT_CM, 2.0 * CMU_UNIT_CM];

/// The floor of a clip: the lowest height any contact point reaches.
pub fn floor_height(frames: &[Positions]) -> f64 {
    frames
        .iter()
        .flat_map(|p| CONTACT_JOINTS.iter().map(move |&j| p[j].y))
        .fold(f64::INFINITY, f64::min)
}

/// Contact flags per frame (positions in cm at 60 fps): a point is in contact when it moves
/// less than [`CONTACT_STEP_CM`] to the next frame and is less than [`CONTACT_HEIGHT_CM`]
/// above the floor ([`floor_height`]). The last frame repeats the one before.
pub fn foot_contacts(frames: &[Positions]) -> Vec<[bool; 4]> {
    let floor = floor_height(frames);
    let n = frames.len();
    (0..n)
        .map(|t| {
            if n < 2 {
                return [false; 4];
            }
            let (a, b) = if t + 1 < n { (t, t + 1) } else { (t - 1, t) };
            std::array::from_fn(|k| {
                let j = CONTACT_JOINTS[k];
                let step = (frames[b][j] - frames[a][j]).norm_squared();
                let height = frames[a][j].y - floor;
                step < CONTACT_STEP_CM * CONTACT_STEP_CM && height < CONTACT_HEIGHT_CM[k % 2]
            })
        })
        .collect()
}
