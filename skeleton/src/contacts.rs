//! Foot contacts: Holden's rule, in centimetres at 60 fps.

use crate::canonical::{CONTACT_JOINTS, Positions};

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

/// Frames (at 60 fps, centred) over which each contact point's height is averaged before
/// [`floor_height`] takes the lowest: 0.15 s, under a running stride's stance. With 1 cm of
/// jitter on three real walks the floor fell 0.21 to 0.55 cm where the lowest sample fell
/// 0.75 to 1.83 (15 frames: -0.16 to 0.33, but a run's stance is about that long); the clean
/// floors rose 0 to 0.12 cm (5 frames: 0.18 to 0.78 with jitter, 0 to 0.09 clean).
pub const FLOOR_SMOOTHING_FRAMES: usize = 9;

/// The floor of a clip: the lowest height a contact point reaches, each point's height first
/// averaged over [`FLOOR_SMOOTHING_FRAMES`] (fewer at the clip's ends). A foot standing holds
/// its height for longer than that, so a clean clip's floor stays at its feet's; on noisy
/// capture the lowest single sample was the noise's deepest dip, and the whole clip, grounded
/// on it, floated by that much (1 cm of jitter: 1.6 to 2 cm).
pub fn floor_height(frames: &[Positions]) -> f64 {
    CONTACT_JOINTS
        .iter()
        .map(|&j| {
            let heights: Vec<f64> = frames.iter().map(|frame| frame[j].y).collect();
            lowest_average_height(&heights)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The lowest value of one contact point's heights (one per frame, 60 fps), each first
/// averaged over [`FLOOR_SMOOTHING_FRAMES`] centred frames (fewer at the ends): the rule of
/// [`floor_height`] for one point. Infinite for no frames.
pub fn lowest_average_height(heights: &[f64]) -> f64 {
    centred_means(heights, FLOOR_SMOOTHING_FRAMES / 2)
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

/// Each value of `values` averaged with the `half` values either side of it (fewer at the
/// ends), from running sums: linear in the length whatever `half`.
pub fn centred_means(values: &[f64], half: usize) -> Vec<f64> {
    let n = values.len();
    // Running sums: sums[t] = values 0..t.
    let mut sums = Vec::with_capacity(n + 1);
    sums.push(0.0);
    for value in values {
        sums.push(sums.last().copied().unwrap_or(0.0) + value);
    }
    (0..n)
        .map(|t| {
            let (from, to) = (t.saturating_sub(half), (t + half + 1).min(n));
            (sums[to] - sums[from]) / (to - from) as f64
        })
        .collect()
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
