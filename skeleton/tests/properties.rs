//! Properties of forward kinematics, Euler channels, bodies and features on random input.

use approx::assert_relative_eq;
use mocap_io::Bvh;
use mocap_skeleton::nalgebra::{UnitQuaternion, Vector3};
use mocap_skeleton::strategies;
use mocap_skeleton::*;
use proptest::prelude::*;

/// A motion of `skeleton` with the given local rotations repeated with a drift per frame.
fn motion_of(
    skeleton: &Skeleton,
    poses: &[Vec<UnitQuaternion<f64>>],
    root: Vector3<f64>,
) -> Motion {
    let mut translations = Vec::new();
    let mut rotations = Vec::new();
    for (f, pose) in poses.iter().enumerate() {
        let mut t = skeleton.offsets().to_vec();
        t[0] = root * f as f64;
        translations.extend(t);
        rotations.extend(pose.iter().copied());
    }
    Motion::new(skeleton.clone(), 60.0, translations, rotations)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Mirroring exchanges left and right: twice is the identity, every bone keeps its twin's
    /// length, and the features of the mirror image rebuild the mirror of what the features
    /// of the original rebuild (root velocity, yaw and local positions all mirror together).
    #[test]
    fn the_mirror_image_is_the_same_motion_left_for_right(
        (body, poses) in strategies::body().prop_flat_map(|b| {
            let n = b.skeleton().len();
            (Just(b), prop::collection::vec(strategies::pose(n, 40.0), 3..6))
        }),
        root in prop::array::uniform3(-5.0..5.0f64),
    ) {
        let skeleton = body.skeleton();
        let mut motion = motion_of(&skeleton, &poses, Vector3::from(root));
        for f in 0..motion.frame_count() {
            motion.translations_mut(f)[0].y += 90.0;
        }
        let original = body_positions(&motion);
        let mirrored = mirror_positions(&original);
        let twice = mirror_positions(&mirrored);
        prop_assert_eq!(&twice, &original);
        let twin = |j: usize| {
            let mut out = j;
            for (l, r) in joint::LEGS[0].iter().zip(&joint::LEGS[1]).chain(joint::ARMS[0].iter().zip(&joint::ARMS[1])) {
                if j == *l { out = *r }
                if j == *r { out = *l }
            }
            out
        };
        for (m, o) in mirrored.iter().zip(&original) {
            for j in 1..JOINT_COUNT {
                let p = PARENTS[j].unwrap();
                let (a, b) = ((m[j] - m[p]).norm(), (o[twin(j)] - o[PARENTS[twin(j)].unwrap()]).norm());
                prop_assert!((a - b).abs() < 1e-9, "bone {j}: {a} vs {b}");
            }
        }
        let (from_original, _) = positions_from_features(&features(&original));
        let (from_mirrored, _) = positions_from_features(&features(&mirrored));
        for (a, b) in mirror_positions(&from_original).iter().zip(&from_mirrored) {
            for j in 0..JOINT_COUNT {
                prop_assert!((a[j] - b[j]).norm() < 1e-6, "joint {j}: {} vs {}", a[j], b[j]);
            }
        }
    }

    #[test]
    fn forward_kinematics_keeps_every_bone_length(
        (skeleton, pose) in strategies::skeleton(30)
            .prop_flat_map(|s| { let n = s.len(); (Just(s), strategies::pose(n, 180.0)) })
    ) {
        let (positions, _) = skeleton.forward_kinematics(skeleton.offsets(), &pose);
        for j in 1..skeleton.len() {
            let p = skeleton.parents()[j].unwrap();
            let length = (positions[j] - positions[p]).norm();
            assert_relative_eq!(length, skeleton.offsets()[j].norm(), max_relative = 1e-12);
        }
    }

    #[test]
    fn motions_survive_bvh_text_for_any_pose(
        (skeleton, poses) in strategies::skeleton(20).prop_flat_map(|s| {
            let n = s.len();
            (Just(s), prop::collection::vec(strategies::pose(n, 180.0), 1..4))
        }),
        root in prop::array::uniform3(-50.0..50.0f64),
    ) {
        let motion = motion_of(&skeleton, &poses, Vector3::from(root));
        let text = motion.to_bvh(1.0).to_text();
        let back = Motion::from_bvh(&Bvh::parse(&text).unwrap(), 1.0).unwrap();
        let (a, b) = (motion.world_positions(), back.world_positions());
        for (fa, fb) in a.iter().zip(&b) {
            for (pa, pb) in fa.iter().zip(fb) {
                prop_assert!((pa - pb).norm() < 1e-9, "{pa} vs {pb}");
            }
        }
        for f in 0..motion.frame_count() {
            for (qa, qb) in motion.rotations(f).iter().zip(back.rotations(f)) {
                prop_assert!(qa.angle_to(qb) < 1e-9);
            }
        }
    }

    #[test]
    fn ratios_scale_their_groups_and_are_recovered(
        body in strategies::body(),
        ratios in prop::array::uniform5(0.5..2.0f64),
    ) {
        let scaled = body.scaled(&ratios);
        for child in 1..JOINT_COUNT {
            let r = ratios[BoneGroup::of_bone(child) as usize];
            assert_relative_eq!(scaled.length(child), body.length(child) * r, max_relative = 1e-12);
        }
        let recovered = scaled.ratios_to(&body);
        for g in 0..5 {
            assert_relative_eq!(recovered[g], ratios[g], max_relative = 1e-12);
        }
    }

    #[test]
    fn tpose_has_the_body_lengths_and_stands_on_the_floor(body in strategies::body()) {
        let tpose = body.tpose();
        let measured = Body::measure(&tpose);
        for child in 1..JOINT_COUNT {
            assert_relative_eq!(measured.length(child), body.length(child), max_relative = 1e-12);
        }
        let lowest = CONTACT_JOINTS.iter().map(|&j| tpose[j].y).fold(f64::INFINITY, f64::min);
        prop_assert!(lowest.abs() < 1e-9, "lowest foot point at {lowest}");
        // Facing +Z with the left side at +X.
        prop_assert!(tpose[joint::LEFT_ARM].x > 0.0 && tpose[joint::RIGHT_ARM].x < 0.0);
        prop_assert!(tpose[joint::LEFT_TOE].z > tpose[joint::LEFT_FOOT].z);
        // The body's skeleton in its zero pose is the same T-pose.
        let rest = body.skeleton().rest_positions();
        for j in 0..JOINT_COUNT {
            prop_assert!((rest[SKELETON_INDEX[j]] - tpose[j]).norm() < 1e-9);
        }
    }

    #[test]
    fn features_round_trip_on_random_walks(
        body in strategies::body(),
        speed in 0.0..3.0f64,
        turn in -0.02..0.02f64,
        start_facing in -3.1..3.1f64,
        sway in prop::collection::vec(strategies::rotation(25.0), SKELETON_JOINT_COUNT),
        frames in 2usize..240,
    ) {
        let positions = synthetic_walk(&body, frames, speed, turn, start_facing, &sway);
        let values = features(&positions);
        prop_assert!(values.iter().all(|f| f[..3].iter().all(|v| *v == 0.0)));
        // Positions come back up to the first frame's reference point and facing.
        let (rebuilt, rebuilt_trajectory) = positions_from_features(&values);
        let original = trajectory(&positions);
        let undo = mocap_skeleton::nalgebra::Rotation3::from_axis_angle(
            &Vector3::y_axis(), -original.facing[0]);
        for (frame, (a, b)) in positions.iter().zip(&rebuilt).enumerate() {
            for j in 0..JOINT_COUNT {
                let expected = undo * (a[j] - original.points[0]);
                prop_assert!((expected - b[j]).norm() < 1e-4, "frame {frame} joint {j}");
            }
        }
        // And features of the rebuilt positions, on the rebuilt trajectory, are the same.
        let again = features_with_trajectory(&rebuilt, &rebuilt_trajectory);
        for (a, b) in values.iter().zip(&again) {
            for k in 0..FEATURE_COUNT {
                prop_assert!((a[k] - b[k]).abs() < 1e-9, "value {k}: {} vs {}", a[k], b[k]);
            }
        }
    }

    #[test]
    fn resampling_turns_halfway_between_frames_but_never_across_a_jump(
        (skeleton, joint) in strategies::skeleton(8).prop_flat_map(|s| {
            let n = s.len();
            (Just(s), 0..n)
        }),
        axis in (-1.0..1.0f64, -1.0..1.0f64, 0.1..1.0f64),
        turn in 0.01..JUMP_TURN_RADIANS - 0.01,
        jump in JUMP_TURN_RADIANS + 0.01..std::f64::consts::PI - 0.01,
    ) {
        // Three frames: `joint` turns by `turn`, then jumps by `jump`, about one axis.
        let axis = mocap_skeleton::nalgebra::Unit::new_normalize(Vector3::new(axis.0, axis.1, axis.2));
        let n = skeleton.len();
        let pose = |angle: f64| {
            let mut pose = vec![UnitQuaternion::identity(); n];
            pose[joint] = UnitQuaternion::from_axis_angle(&axis, angle);
            pose
        };
        let motion = motion_of(&skeleton, &[pose(0.0), pose(turn), pose(turn + jump)], Vector3::x());
        let up = motion.resample(120.0);
        prop_assert_eq!(up.frame_count(), 5);
        let angle = |f: usize, g: usize| up.rotations(f)[joint].angle_to(&motion.rotations(g)[joint]);
        // Halfway through a turn: half of it from either side.
        prop_assert!((angle(1, 0) - 0.5 * turn).abs() < 1e-9, "{} of {turn}", angle(1, 0));
        // Across the jump: the earlier frame as it is, its root where it was; and the jump
        // is found where it is.
        prop_assert_eq!(motion.jumps(), vec![(2, vec![joint])]);
        prop_assert!(angle(3, 1) < 1e-12, "{} from the frame before the jump", angle(3, 1));
        prop_assert!((up.translations(3)[0] - motion.translations(1)[0]).norm() < 1e-12);
    }

    #[test]
    fn resampling_up_and_back_down_gives_the_frames_back(
        (skeleton, poses) in strategies::skeleton(8).prop_flat_map(|s| {
            let n = s.len();
            (Just(s), prop::collection::vec(strategies::pose(n, 60.0), 2..20))
        }),
    ) {
        let motion = motion_of(&skeleton, &poses, Vector3::new(1.0, 0.0, 2.0));
        let up = motion.resample(120.0);
        prop_assert_eq!(up.frame_count(), 2 * motion.frame_count() - 1);
        let down = up.resample(60.0);
        prop_assert_eq!(down.frame_count(), motion.frame_count());
        for f in 0..motion.frame_count() {
            for (a, b) in motion.rotations(f).iter().zip(down.rotations(f)) {
                prop_assert!(a.angle_to(b) < 1e-9);
            }
            for (a, b) in motion.translations(f).iter().zip(down.translations(f)) {
                prop_assert!((a - b).norm() < 1e-9);
            }
        }
    }
}

/// Canonical positions of `body` walking: the T-pose swayed by fixed rotations, the hips
/// moving `speed` cm per frame along a facing that turns by `turn` radians per frame.
fn synthetic_walk(
    body: &Body,
    frames: usize,
    speed: f64,
    turn: f64,
    start_facing: f64,
    sway: &[UnitQuaternion<f64>],
) -> Vec<Positions> {
    let skeleton = body.skeleton();
    let mut root = Vector3::new(0.0, body.hip_height(), 0.0);
    let mut out = Vec::with_capacity(frames);
    for f in 0..frames {
        let facing = start_facing + turn * f as f64;
        let heading = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), facing);
        let phase = (f as f64 * 0.1).sin();
        let mut rotations: Vec<UnitQuaternion<f64>> = sway
            .iter()
            .map(|q| UnitQuaternion::identity().nlerp(q, phase.abs()))
            .collect();
        rotations[0] = heading;
        let mut translations = skeleton.offsets().to_vec();
        translations[0] = root;
        let (positions, _) = skeleton.forward_kinematics(&translations, &rotations);
        out.push(std::array::from_fn(|j| positions[SKELETON_INDEX[j]]));
        root += heading * Vector3::new(0.0, 0.0, speed);
    }
    out
}
