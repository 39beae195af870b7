//! Posing a rig on canonical positions (`RigPoser`): a rig posed on the positions of its own
//! motion must find that motion again (the same mapped points).

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_ik::RigPoser;
use mocap_skeleton::{JOINT_COUNT, MappedClip};

/// Poses the rig of `clip` (rest: its first frame) on the canonical positions of its own first
/// `frames` frames; returns the mean and worst distance of its mapped points.
fn pose_own_motion(clip: &MappedClip, frames: usize) -> (f64, f64) {
    let motion = &clip.motion;
    let skeleton = motion.skeleton();
    let targets = clip.resolved.motion_positions(motion);
    let targets = &targets[..frames.min(targets.len())];
    let mut poser = RigPoser::new(
        skeleton,
        &clip.resolved,
        motion.translations(0),
        motion.rotations(0),
    );
    let (posed, _) = poser.pose_motion(targets, motion.fps());
    let (mut sum, mut worst) = (0.0, 0.0_f64);
    for (f, target) in targets.iter().enumerate() {
        let reached = poser.mapped_points(posed.translations(f), posed.rotations(f));
        for (a, b) in reached.iter().zip(target) {
            sum += (a - b).norm();
            worst = worst.max((a - b).norm());
        }
    }
    (sum / (targets.len() * JOINT_COUNT) as f64, worst)
}

#[test]
fn real_rigs_posed_on_their_own_motion_find_it_again() {
    let Some(data) = mocap_data::mocap_data("real_rigs_posed_on_their_own_motion_find_it_again")
    else {
        return;
    };
    for clip in [
        "cmu31/pfnn_holden/LocomotionFlat04_000.bvh",
        "cmu21/content/dance.bvh",
        "fixtures/bandai22_walk_happy_002.bvh",
        "fixtures/mocapbank19_test.bvh",
    ] {
        let mapped = MappedClip::read(data.join(clip), None).unwrap();
        let (mean, worst) = pose_own_motion(&mapped, 200);
        eprintln!("{clip}: mean {mean:.2e} cm, worst {worst:.2e} cm");
        // Rigs whose chest carries the neck and arms rigidly (CMU) are posed exactly. Where a
        // clavicle moves between chest and arm (Bandai's Shoulder_L), the
        // chest's turn about the spine fits both arms at once and each arm lands up to
        // 0.07 cm off (measured); 0.1 cm bounds it.
        assert!(worst < 0.1, "{clip}: {mean} cm mean, {worst} cm worst");
    }
}
