//! Solving a whole motion, frame by frame, each frame starting from the last one's answer.

use mocap_skeleton::Motion;

use crate::{IkReport, IkSolver, Target};

/// Solves every frame of `initial` (a motion of the solver's skeleton) for the targets that
/// `targets(frame, &mut list)` puts in `list`.
///
/// Frame 0 starts from `initial`'s frame 0; every later frame from the previous frame's
/// solved rotations, with `initial`'s translations of that frame (so its root position is the
/// starting guess when the root moves, and the position kept when it does not).
///
/// # Panics
/// When `initial` is not a motion of the solver's skeleton.
#[track_caller]
pub fn solve_motion(
    solver: &mut IkSolver,
    initial: &Motion,
    mut targets: impl FnMut(usize, &mut Vec<Target>),
) -> (Motion, Vec<IkReport>) {
    assert_eq!(
        initial.skeleton().len(),
        solver.skeleton().len(),
        "the motion is not of the solver's skeleton"
    );
    let frames = initial.frame_count();
    let mut list = Vec::new();
    let mut reports = Vec::with_capacity(frames);
    let mut all_translations = Vec::with_capacity(frames * initial.skeleton().len());
    let mut all_rotations = Vec::with_capacity(frames * initial.skeleton().len());
    let mut rotations = if frames > 0 {
        initial.rotations(0).to_vec()
    } else {
        Vec::new()
    };
    for frame in 0..frames {
        let mut translations = initial.translations(frame).to_vec();
        list.clear();
        targets(frame, &mut list);
        reports.push(solver.solve(&mut translations, &mut rotations, &list));
        all_translations.extend_from_slice(&translations);
        all_rotations.extend_from_slice(&rotations);
    }
    let solved = Motion::new(
        initial.skeleton().clone(),
        initial.fps(),
        all_translations,
        all_rotations,
    );
    (solved, reports)
}
