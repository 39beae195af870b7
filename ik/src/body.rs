//! Fitting a canonical body to canonical joint positions, frame by frame.

use mocap_skeleton::nalgebra::{UnitQuaternion, Vector3};
use mocap_skeleton::{Body, JOINT_COUNT, Motion, Positions, SKELETON_INDEX, trajectory};

use crate::{Damping, IkConfig, IkReport, IkSolver, Target, solve_motion};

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
