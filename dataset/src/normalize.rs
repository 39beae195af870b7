//! Step 1 of the paper's data processing: every clip onto the reference body.

use mocap_ik::{IkConfig, IkReport, fit_body};
use mocap_skeleton::nalgebra::Vector3;
use mocap_skeleton::{Body, JOINT_COUNT, Motion, Positions, body_positions, floor_height};

use crate::DatasetError;

/// A clip on the reference body.
#[derive(Clone, Debug)]
pub struct Normalized {
    /// The Procrustes scale from the source's T-pose to the reference's.
    pub alpha: f64,
    /// The source body (median bone lengths over the clip).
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

/// Puts a clip (canonical joint positions at 60 fps, cm) on `reference`.
///
/// The floor ([`floor_height`]) is moved to y = 0. The source body is measured
/// from the clip; weighted Procrustes between its T-pose and the reference's gives `alpha`;
/// every frame's positions are scaled by `alpha` about the origin (so feet stay on the floor
/// and strides shrink with the body); IK poses the reference body onto them, all 21 joints
/// with `weights`, each frame warm-started from the last. Frame 0 starts from the T-pose
/// turned to the clip's first facing direction. The fitted clip's lowest heel or toe is put
/// back on the floor.
pub fn normalize(
    positions: &[Positions],
    reference: &Body,
    weights: &[f64; JOINT_COUNT],
    ik: IkConfig,
) -> Result<Normalized, DatasetError> {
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
    let floor = floor_height(positions);
    let grounded: Vec<Positions> = positions
        .iter()
        .map(|p| p.map(|q| Vector3::new(q.x, q.y - floor, q.z)))
        .collect();
    let source_body = Body::measure_median(&grounded);
    let scaled = mocap_procrustes::paper_scale(&source_body.tpose(), &reference.tpose(), weights)
        .map_err(DatasetError::Procrustes)?;
    let alpha = scaled.alpha;
    let targets: Vec<Positions> = grounded.iter().map(|p| p.map(|q| q * alpha)).collect();
    let (mut motion, reports) = fit_body(reference, &targets, weights, ik);
    // Where the reference body cannot take the source's proportions, IK leaves the feet a
    // little off the targets, so the fitted clip gets its own floor at y = 0 again.
    let fitted_floor = floor_height(&body_positions(&motion));
    for f in 0..motion.frame_count() {
        motion.translations_mut(f)[0].y -= fitted_floor;
    }
    let positions = body_positions(&motion);
    Ok(Normalized {
        alpha,
        source_body,
        motion,
        positions,
        targets,
        reports,
    })
}
