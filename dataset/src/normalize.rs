//! Step 1 of the paper's data processing: every clip onto the reference body.

use mocap_ik::{IkConfig, IkReport, fit_body};
use mocap_skeleton::nalgebra::Vector3;
use mocap_skeleton::{Body, JOINT_COUNT, Motion, Positions, body_positions, floor_height};

use crate::DatasetError;
use crate::filter::position_noise;
use crate::floor::capture_floor;

/// The weight of each canonical joint in normalization's Procrustes scale and IK fit
/// (SPEC.md's w_j): the Hips [`NORMALIZE_HIPS_WEIGHT`], every other joint 1. What the
/// baseline retargeter (`retarget_positions_onto`) and `prepare` normalize with.
pub const NORMALIZE_WEIGHTS: [f64; JOINT_COUNT] = {
    let mut weights = [1.0; JOINT_COUNT];
    weights[mocap_skeleton::joint::HIPS] = NORMALIZE_HIPS_WEIGHT;
    weights
};

/// The Hips' weight in [`NORMALIZE_WEIGHTS`] (not in the paper, whose weights SPEC.md
/// leaves open). With every joint weighted alike, where the reference body cannot take the
/// source's proportions the fit has a direction it hardly feels: the root slid forward or
/// back with the spine pitched against it. The fit parked the reference's Hips 5.6 cm from
/// the source's on Bandai clips, and under capture noise the root wandered along that
/// direction: with 1 cm of jitter, even low-passed at 6 Hz, the root stood 1.42 cm RMS off
/// the clean fit's along the clips' forward axis against 0.22 across it. Measured
/// (30 Bandai validation clips and 13 CMU clips, the first body of
/// ARCHITECTURE.md, 1 cm of jitter; distance to the clean baseline, noisy baseline /
/// filtered baseline, cm): weight 1: Bandai 1.37 / 0.69, CMU 1.26 / 0.64; 3: 1.24 / 0.62,
/// 1.27 / 0.64; 5: 1.25 / 0.62, 1.28 / 0.65; 10: 1.27 / 0.62, 1.30 / 0.65; 30: 1.30 / 0.62,
/// 1.32 / 0.66. The filtered baseline's root velocity on Bandai went from 0.35 to 0.16 cm a
/// frame off the clean source's, its jerk from 29 k to 21 k cm/s³. On the clean clips the
/// fitted Hips stand 4.3 cm from the alpha-scaled source's instead of 5.6 (CMU 0.38 -> 0.25),
/// the mean over all joints 2.32 -> 2.38 cm (CMU 0.67 -> 0.69), and the normalized clips
/// moved 0.55 cm (CMU 0.05).
pub const NORMALIZE_HIPS_WEIGHT: f64 = 3.0;

/// How a clip is put on the reference body before its IK: `(x, y - floor, z) * alpha`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grounding {
    /// The source's floor (cm, in the source's heights), moved to y = 0.
    pub floor: f64,
    /// The Procrustes scale from the source's T-pose to the reference's.
    pub alpha: f64,
}

impl Grounding {
    /// The grounding of a clip already on the reference body, its floor at y = 0: a
    /// normalized clip cleaned of noise, normalized again.
    pub const ON_REFERENCE: Grounding = Grounding {
        floor: 0.0,
        alpha: 1.0,
    };
}

/// A clip on the reference body.
#[derive(Clone, Debug)]
pub struct Normalized {
    /// The source's floor (cm, in the source's heights) that was moved to y = 0: its
    /// [`capture_floor`], or the one [`normalize_on`] was given.
    pub floor: f64,
    /// The Procrustes scale from the source's T-pose to the reference's: measured, or the one
    /// [`normalize_on`] was given.
    pub alpha: f64,
    /// The source body (median bone lengths over the clip, less the capture noise's
    /// lengthening).
    pub source_body: Body,
    /// The motion of the reference body's skeleton ([`Body::skeleton`]), 60 fps.
    pub motion: Motion,
    /// Its canonical joint positions per frame (cm, floor at y = 0).
    pub positions: Vec<Positions>,
    /// The alpha-scaled source positions IK was asked to reach.
    pub targets: Vec<Positions>,
    /// One IK report per frame.
    pub reports: Vec<IkReport>,
}

impl Normalized {
    /// The floor and scale this clip was put on the reference body with.
    pub fn grounding(&self) -> Grounding {
        Grounding {
            floor: self.floor,
            alpha: self.alpha,
        }
    }

    /// How far the fitted joints landed from the alpha-scaled source: mean and largest
    /// distance over every joint of every frame (cm).
    pub fn target_errors(&self) -> (f64, f64) {
        let errors: Vec<f64> = self
            .positions
            .iter()
            .zip(&self.targets)
            .flat_map(|(a, b)| (0..JOINT_COUNT).map(move |j| (a[j] - b[j]).norm()))
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
        (mean, errors.iter().copied().fold(0.0, f64::max))
    }
}

/// How [`normalize`] puts a clip on `reference` before its IK: the clip's floor height
/// ([`capture_floor`]), so that `(x, y - floor, z) * alpha` are the IK's targets, and
/// `alpha`, the weighted Procrustes scale from the source body's T-pose to the reference's.
pub fn floor_and_scale(
    positions: &[Positions],
    reference: &Body,
    weights: &[f64; JOINT_COUNT],
) -> Result<(f64, f64), DatasetError> {
    let (grounding, _, _) = ground_and_scale(positions, None, reference, weights)?;
    Ok((grounding.floor, grounding.alpha))
}

/// The grounding (`given`, or the clip's [`capture_floor`] and measured alpha), the clip on
/// its floor and the source body measured on it.
fn ground_and_scale(
    positions: &[Positions],
    given: Option<Grounding>,
    reference: &Body,
    weights: &[f64; JOINT_COUNT],
) -> Result<(Grounding, Vec<Positions>, Body), DatasetError> {
    if positions.is_empty() {
        return Err(DatasetError::TooShort {
            frames: 0,
            needed: 1,
        });
    }
    if positions
        .iter()
        .flatten()
        .any(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(DatasetError::NotFinite("source positions"));
    }
    let floor = given.map_or_else(|| capture_floor(positions), |g| g.floor);
    let grounded: Vec<Positions> = positions
        .iter()
        .map(|p| p.map(|q| Vector3::new(q.x, q.y - floor, q.z)))
        .collect();
    let source_body =
        without_noise_lengthening(&Body::measure_median(&grounded), position_noise(&grounded));
    let alpha = match given {
        Some(given) => given.alpha,
        None => {
            mocap_procrustes::paper_scale(&source_body.tpose(), &reference.tpose(), weights)
                .map_err(DatasetError::Procrustes)?
                .alpha
        }
    };
    Ok((Grounding { floor, alpha }, grounded, source_body))
}

/// `body` measured on a clip with white noise of `deviation` (cm per coordinate) on every
/// joint, with the noise's lengthening taken out of each bone. The noise moves a bone's two
/// ends apart on average: a bone of length L measures about sqrt(L² + 4 s²), its ends' noise
/// across it adding to its length and none of it subtracting. With 1 cm of jitter that
/// lowered alpha 0.22 % on Bandai clips and the denoised baseline's hips stood 0.11 cm under
/// the clean baseline's (ARCHITECTURE.md, mocap-dataset).
fn without_noise_lengthening(body: &Body, deviation: f64) -> Body {
    let noise = 4.0 * deviation * deviation;
    Body::from_lengths(
        body.lengths()
            .map(|length| (length * length - noise).max(0.25 * length * length).sqrt()),
    )
}

/// Puts a clip (canonical joint positions at 60 fps, cm) on `reference`.
///
/// The floor ([`capture_floor`]: the lowest foot height, read so that capture noise does not
/// lower it) is moved to y = 0. The source body is measured
/// from the clip; weighted Procrustes between its T-pose and the reference's gives `alpha`;
/// every frame's positions are scaled by `alpha` about the origin (so feet stay on the floor
/// and strides shrink with the body); IK poses the reference body onto them, all 21 joints
/// with `weights`, each frame warm-started from the last. Frame 0 starts from the T-pose
/// turned to the clip's first facing direction. The fitted clip's lowest heel or toe is put
/// back where the targets' is.
pub fn normalize(
    positions: &[Positions],
    reference: &Body,
    weights: &[f64; JOINT_COUNT],
    ik: IkConfig,
) -> Result<Normalized, DatasetError> {
    normalize_grounded(positions, None, reference, weights, ik)
}

/// [`normalize`] with the source's floor and scale given instead of read from it: for a clip
/// cleaned of capture noise, which is put on the reference body as the noisy clip it came
/// from was ([`Normalized::grounding`]; [`Grounding::ON_REFERENCE`] for a normalized clip
/// cleaned). Read again on the cleaned clip, both would move with what the cleaning leaves
/// and takes: a low-passed clip's feet keep the noise's slow part, whose lowest dip sank the
/// floor of 30 Bandai validation clips with 1 cm of jitter 0.37 cm even after a 6 Hz
/// low-pass, and smoothing a noisy fitted clip shortens its bones, which raises alpha
/// (ARCHITECTURE.md, mocap-dataset).
pub fn normalize_on(
    positions: &[Positions],
    grounding: Grounding,
    reference: &Body,
    weights: &[f64; JOINT_COUNT],
    ik: IkConfig,
) -> Result<Normalized, DatasetError> {
    if !(grounding.floor.is_finite() && grounding.alpha.is_finite() && grounding.alpha > 0.0) {
        return Err(DatasetError::NotFinite("grounding"));
    }
    normalize_grounded(positions, Some(grounding), reference, weights, ik)
}

fn normalize_grounded(
    positions: &[Positions],
    given: Option<Grounding>,
    reference: &Body,
    weights: &[f64; JOINT_COUNT],
    ik: IkConfig,
) -> Result<Normalized, DatasetError> {
    let (Grounding { floor, alpha }, grounded, source_body) =
        ground_and_scale(positions, given, reference, weights)?;
    let targets: Vec<Positions> = grounded.iter().map(|p| p.map(|q| q * alpha)).collect();
    let (mut motion, reports) = fit_body(reference, &targets, weights, ik);
    // Where the reference body cannot take the source's proportions, IK leaves the feet a
    // little off the targets, so the fitted clip's floor is put where the targets' is. Both
    // read by the same rule, so that the noise they share does not move the clip: the
    // fitted clip's own floor alone sinks with the noise as the source's does.
    let fitted_floor = floor_height(&body_positions(&motion)) - floor_height(&targets);
    for f in 0..motion.frame_count() {
        motion.translations_mut(f)[0].y -= fitted_floor;
    }
    let positions = body_positions(&motion);
    Ok(Normalized {
        floor,
        alpha,
        source_body,
        motion,
        positions,
        targets,
        reports,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bodies of other proportions (arms, legs and spine each 0.7, 1.05 or 1.4 times the
    /// reference's: 27, the corners of the range included) standing in their T-pose for 10 s
    /// under 1 cm of jitter, 16 seeded draws each: their bones measured as they are read them
    /// longer (alpha lower, 0.1 to 0.3 %); with the noise's lengthening taken out, alpha moves
    /// under a fifth of that. One draw is not enough: each bone's median over 600 frames moves
    /// by 0.04 cm from draw to draw, as much as the noise lengthens it; over 16 draws the
    /// mean's standard error is a quarter of one draw's. Measured: alpha moves at most 0.081
    /// of the plain bones' move over the 27 bodies, against the bound's 0.2. (Drawn at random
    /// each run, as a property test, it once failed by chance: proptest kept the case.)
    #[test]
    fn capture_noise_does_not_move_alpha() {
        const DRAWS: u64 = 16;
        let reference = Body::reference();
        let alpha = |positions: &[Positions]| {
            floor_and_scale(positions, &reference, &NORMALIZE_WEIGHTS)
                .unwrap()
                .1
        };
        let plain = |positions: &[Positions]| {
            let measured = Body::measure_median(positions);
            mocap_procrustes::paper_scale(&measured.tpose(), &reference.tpose(), &NORMALIZE_WEIGHTS)
                .unwrap()
                .alpha
        };
        let grid = [0.7, 1.05, 1.4];
        let bodies: Vec<[f64; 3]> = (0..27)
            .map(|k| [grid[k / 9], grid[k / 3 % 3], grid[k % 3]])
            .collect();
        for (b, &ratios) in bodies.iter().enumerate() {
            let [arms, legs, spine] = ratios;
            let body = reference.scaled(&mocap_skeleton::symmetric_ratios(arms, legs, spine));
            let clean = vec![body.tpose(); 600];
            let (mut read, mut as_measured) = (0.0, 0.0);
            for draw in 0..DRAWS {
                let mut rng = mocap_nn::Rng::new(DRAWS * b as u64 + draw);
                let noisy = crate::filter::jittered(&clean, 1.0, || rng.normal());
                read += (alpha(&noisy) / alpha(&clean) - 1.0) / DRAWS as f64;
                as_measured += (plain(&noisy) / plain(&clean) - 1.0) / DRAWS as f64;
            }
            assert!(
                as_measured < -1e-3,
                "{ratios:?}: the plain bones moved alpha {as_measured}"
            );
            assert!(
                read.abs() < 0.2 * as_measured.abs(),
                "{ratios:?}: alpha {read} off, plain {as_measured}"
            );
        }
    }
}
