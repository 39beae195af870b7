//! The baseline on a cleaned source: low-passed (`eval`'s filtered row) or cleaned by the
//! learned denoiser (the denoised baseline).

use std::fmt;

use mocap_dataset::filter::{EVAL_CUTOFF_HZ, low_pass};
use mocap_dataset::{
    Baseline, DatasetError, Grounding, NORMALIZE_WEIGHTS, floor_and_scale, retarget_cleaned_onto,
};
use mocap_nn::{Denoiser, noise_covariance};
use mocap_skeleton::nalgebra::{Rotation3, Vector3};
use mocap_skeleton::{Body, Positions, features_with_trajectory, trajectory};
use ndarray::Array2;
use serde::Serialize;

use crate::model::JOINT_CHANNELS;

/// What the denoiser did to a clip.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DenoiseReport {
    /// The noise estimated on the normalized source (the bank's own reading,
    /// [`mocap_nn::Denoised::noise_lags`], at lag 0, white and smoothed over time together):
    /// cm per coordinate, the root mean square over the channels.
    pub noise_cm_per_coordinate: f64,
    /// Its white part alone ([`noise_covariance`], from fourth differences), the same way.
    pub white_noise_cm_per_coordinate: f64,
    /// Each stretch's blend of the bank as the noise level it stands for (cm per
    /// coordinate; 0 is nothing done), in order; empty for a denoiser of one filter.
    pub stretch_levels_cm: Vec<f64>,
}

impl fmt::Display for DenoiseReport {
    /// One line: the noise, and how hard the stretches were smoothed.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut levels = self.stretch_levels_cm.clone();
        levels.sort_by(f64::total_cmp);
        let smoothing = match (levels.first(), levels.last()) {
            (Some(low), Some(high)) => format!(
                "; its {} stretches of 2 s smoothed as for {low:.2} to {high:.2} cm of noise (median {:.2})",
                levels.len(),
                levels[levels.len() / 2]
            ),
            _ => String::new(),
        };
        write!(
            f,
            "denoiser: noise estimated at {:.2} cm per coordinate on the normalized source (white {:.2}, smoothed over time {:.2}){smoothing}",
            self.noise_cm_per_coordinate,
            self.white_noise_cm_per_coordinate,
            (self.noise_cm_per_coordinate.powi(2) - self.white_noise_cm_per_coordinate.powi(2))
                .max(0.0)
                .sqrt()
        )
    }
}

/// `positions` (canonical joints at 60 fps, cm) cleaned by `model`, in the frame it was
/// learnt in: the clip put on the floor and scaled by normalization's alpha (the reference
/// body's size, as the dataset's X is), each joint relative to the clip's reference point
/// in its facing (SPEC.md's features, whose path is already smoothed), cleaned, and put
/// back on the same path, floor and scale. The pipeline passes the normalized source (the
/// reference body already, alpha near 1): on a raw source of other proportions the filters,
/// which know the reference body's rigid relations, pulled the joints towards them.
pub fn denoise_positions(
    positions: &[Positions],
    model: &Denoiser<f32>,
) -> Result<(Vec<Positions>, DenoiseReport), DatasetError> {
    let (floor, alpha) = floor_and_scale(positions, &Body::reference(), &NORMALIZE_WEIGHTS)?;
    let scaled: Vec<Positions> = positions
        .iter()
        .map(|p| p.map(|q| Vector3::new(q.x, q.y - floor, q.z) * alpha))
        .collect();
    let path = trajectory(&scaled);
    let features = features_with_trajectory(&scaled, &path);
    let local = Array2::from_shape_fn((features.len(), JOINT_CHANNELS.len()), |(t, c)| {
        features[t][JOINT_CHANNELS.start + c] as f32
    });
    let per_coordinate =
        |covariance: &Array2<f64>| (covariance.diag().sum() / local.ncols().max(1) as f64).sqrt();
    let denoised = model.denoise_explained(local.view());
    let report = DenoiseReport {
        noise_cm_per_coordinate: per_coordinate(&denoised.noise_lags[0]),
        white_noise_cm_per_coordinate: per_coordinate(&noise_covariance(local.view())),
        stretch_levels_cm: denoised
            .blends
            .iter()
            .map(|(_, blend)| blend.level)
            .collect(),
    };
    let cleaned = denoised.cleaned;
    let positions = (0..features.len())
        .map(|t| {
            let to_world = Rotation3::from_axis_angle(&Vector3::y_axis(), path.facing[t]);
            std::array::from_fn(|j| {
                let c = |k: usize| f64::from(cleaned[[t, 3 * j + k]]);
                let world = path.points[t] + to_world * Vector3::new(c(0), c(1), c(2));
                world / alpha + Vector3::new(0.0, floor, 0.0)
            })
        })
        .collect();
    Ok((positions, report))
}

/// The baseline on the source of `baseline` cleaned: by `denoiser` where one is given (the
/// normalized source, the frame it was trained in: the denoised baseline), else low-passed
/// at `EVAL_CUTOFF_HZ` (the source itself, as `eval`'s filtered baseline is: low-passing the
/// normalized clip instead kept the noise the normalizing fit had turned into the pose).
pub fn cleaned_baseline(
    baseline: &Baseline,
    body: &Body,
    denoiser: Option<&Denoiser<f32>>,
) -> Result<Baseline, DatasetError> {
    match denoiser {
        Some(denoiser) => Ok(denoised_baseline(baseline, body, denoiser)?.0),
        None => filtered_baseline(baseline, body, EVAL_CUTOFF_HZ),
    }
}

/// The baseline on the source of `baseline` low-passed at `cutoff_hz` (`eval`'s filtered
/// row), grounded on the floor read on the source before the low-pass: the low-passed feet
/// keep the noise's slow part, whose lowest dip would sink the floor.
pub fn filtered_baseline(
    baseline: &Baseline,
    body: &Body,
    cutoff_hz: f64,
) -> Result<Baseline, DatasetError> {
    retarget_cleaned_onto(
        &low_pass(&baseline.source, cutoff_hz, 60.0),
        baseline.normalized.grounding(),
        body,
    )
}

/// The baseline on the normalized source of `baseline` cleaned by `denoiser`, and what the
/// denoiser did.
pub fn denoised_baseline(
    baseline: &Baseline,
    body: &Body,
    denoiser: &Denoiser<f32>,
) -> Result<(Baseline, DenoiseReport), DatasetError> {
    let (cleaned, report) = denoise_positions(&baseline.normalized.positions, denoiser)?;
    // The cleaned clip is the normalized one, on the reference body with its floor at y = 0:
    // read again on the cleaned clip, the floor would sink with the noise the denoiser leaves
    // and alpha rise with the bones its smoothing shortens.
    Ok((
        retarget_cleaned_onto(&cleaned, Grounding::ON_REFERENCE, body)?,
        report,
    ))
}
