//! Step 1 of the paper's data processing: every clip onto the reference body.

use mocap_ik::{Damping, IkConfig, IkReport, IkSolver, Target, solve_motion};
use mocap_skeleton::nalgebra::{UnitQuaternion, Vector3};
use mocap_skeleton::{
    Body, JOINT_COUNT, Motion, Positions, SKELETON_INDEX, floor_height, trajectory,
};

use crate::DatasetError;

/// The IK used to fit a body to positions: adaptive damping, 1e-3 cm, root free.
pub fn fitting_ik() -> IkConfig {
    IkConfig {
        damping: Damping::Adaptive {
            initial: 0.1,
            min: 1e-6,
            max: 1e8,
        },
        max_iterations: 50,
        tolerance: 1e-3,
        move_root: true,
    }
}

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

/// Puts a clip (canonical joint positions at 60 fps, cm) on `reference`.
///
/// The floor (lowest heel or toe of the clip) is moved to y = 0. The source body is measured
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
    let fitted_floor = floor_height(&canonical_positions(&motion));
    for f in 0..motion.frame_count() {
        motion.translations_mut(f)[0].y -= fitted_floor;
    }
    let positions = canonical_positions(&motion);
    Ok(Normalized {
        alpha,
        source_body,
        motion,
        positions,
        targets,
        reports,
    })
}

/// Poses `body`'s skeleton onto canonical positions by IK, frame by frame.
pub fn fit_body(
    body: &Body,
    targets: &[Positions],
    weights: &[f64; JOINT_COUNT],
    ik: IkConfig,
) -> (Motion, Vec<IkReport>) {
    let skeleton = body.skeleton();
    let n = skeleton.len();
    let mut translations = Vec::with_capacity(targets.len() * n);
    for frame in targets {
        let mut t = skeleton.offsets().to_vec();
        t[0] = frame[0];
        translations.extend(t);
    }
    let mut rotations = vec![UnitQuaternion::identity(); targets.len() * n];
    if !targets.is_empty() {
        // Full-body DLS from a T-pose facing away from the target can settle in a twisted
        // pose: start frame 0 facing the way the clip faces.
        let facing = trajectory(&targets[..targets.len().min(60)]).facing[0];
        rotations[0] = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), facing);
    }
    let initial = Motion::new(skeleton.clone(), 60.0, translations, rotations);
    let mut solver = IkSolver::new(&skeleton, ik);
    solve_motion(&mut solver, &initial, |f, list| {
        list.extend(
            (0..JOINT_COUNT).map(|j| Target::joint(SKELETON_INDEX[j], targets[f][j], weights[j])),
        );
    })
}

/// Canonical joint positions of a motion of a body's skeleton.
pub fn canonical_positions(motion: &Motion) -> Vec<Positions> {
    motion
        .world_positions()
        .iter()
        .map(|p| std::array::from_fn(|j| p[SKELETON_INDEX[j]]))
        .collect()
}
