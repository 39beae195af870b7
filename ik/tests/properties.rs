//! What IK must satisfy on random bodies and poses.

use mocap_ik::{Damping, IkConfig, IkSolver, Target};
use mocap_skeleton::nalgebra::{UnitQuaternion, Vector3};
use mocap_skeleton::{Body, SKELETON_INDEX, SKELETON_JOINT_COUNT, Skeleton, joint, strategies};
use proptest::prelude::*;

fn config(max_iterations: usize, move_root: bool) -> IkConfig {
    IkConfig {
        damping: Damping::Adaptive {
            initial: 1.0,
            min: 1e-6,
            max: 1e8,
        },
        max_iterations,
        tolerance: 1e-4,
        move_root,
    }
}

/// A random body, a random pose of it (root moved too) and that pose's joint positions.
fn posed_body() -> impl Strategy<Value = (Skeleton, Vec<UnitQuaternion<f64>>, Vector3<f64>)> {
    (
        strategies::body(),
        strategies::pose(SKELETON_JOINT_COUNT, 70.0),
        prop::array::uniform3(-30.0..30.0f64),
    )
        .prop_map(|(body, pose, shift)| (body.skeleton(), pose, Vector3::from(shift)))
}

fn positions_of(
    skeleton: &Skeleton,
    root: Vector3<f64>,
    rotations: &[UnitQuaternion<f64>],
) -> Vec<Vector3<f64>> {
    let mut translations = skeleton.offsets().to_vec();
    translations[0] = root;
    skeleton.forward_kinematics(&translations, rotations).0
}

fn all_joint_targets(positions: &[Vector3<f64>]) -> Vec<Target> {
    positions
        .iter()
        .enumerate()
        .map(|(j, p)| Target::joint(j, *p, 1.0))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn reaches_targets_made_by_forward_kinematics_and_keeps_bones((skeleton, pose, shift) in posed_body()) {
        let root = skeleton.offsets()[0] + shift;
        let goal = positions_of(&skeleton, root, &pose);
        let targets = all_joint_targets(&goal);
        let mut translations = skeleton.offsets().to_vec();
        let mut rotations = vec![UnitQuaternion::identity(); SKELETON_JOINT_COUNT];
        let mut solver = IkSolver::new(&skeleton, config(200, true));
        let report = solver.solve(&mut translations, &mut rotations, &targets);
        prop_assert!(report.converged && report.residual < 1e-3, "{report:?}");
        let (reached, _) = skeleton.forward_kinematics(&translations, &rotations);
        for j in 0..SKELETON_JOINT_COUNT {
            prop_assert!((reached[j] - goal[j]).norm() < 1e-3, "joint {j}");
        }
        for j in 1..SKELETON_JOINT_COUNT {
            let p = skeleton.parents()[j].unwrap();
            let (length, rest) = ((reached[j] - reached[p]).norm(), skeleton.offsets()[j].norm());
            prop_assert!((length - rest).abs() <= 1e-9 * rest, "bone {j}: {length} vs {rest}");
        }
    }

    #[test]
    fn the_residual_never_grows_under_adaptive_damping((skeleton, pose, shift) in posed_body()) {
        let goal = positions_of(&skeleton, skeleton.offsets()[0] + shift, &pose);
        // Half the targets, moved off their reachable place: a problem with a floor.
        let targets: Vec<Target> = all_joint_targets(&goal)
            .into_iter()
            .step_by(2)
            .map(|t| Target { position: t.position + Vector3::new(3.0, -2.0, 1.0) * (t.joint as f64 * 0.1), ..t })
            .collect();
        let mut previous = f64::INFINITY;
        for iterations in 0..25 {
            let mut translations = skeleton.offsets().to_vec();
            let mut rotations = vec![UnitQuaternion::identity(); SKELETON_JOINT_COUNT];
            let mut solver = IkSolver::new(&skeleton, config(iterations, true));
            let report = solver.solve(&mut translations, &mut rotations, &targets);
            prop_assert!(report.residual.is_finite());
            prop_assert!(report.residual <= previous * (1.0 + 1e-12), "{} after {} steps > {previous}", report.residual, report.iterations);
            previous = report.residual;
        }
    }

    #[test]
    fn unreachable_targets_end_finite_with_the_limb_pointing_at_them(
        body in strategies::body(),
        direction in prop::array::uniform3(-1.0..1.0f64),
        beyond in 1.2..3.0f64,
    ) {
        let direction = Vector3::from(direction);
        prop_assume!(direction.norm() > 0.2);
        let skeleton = body.skeleton();
        let rest = skeleton.rest_positions();
        let shoulder = rest[SKELETON_INDEX[joint::LEFT_ARM]];
        let reach = body.length(joint::LEFT_FORE_ARM) + body.length(joint::LEFT_HAND);
        let goal = shoulder + direction.normalize() * reach * beyond;
        let mut translations = skeleton.offsets().to_vec();
        // Start with a bent elbow, as a real pose would have.
        let mut rotations = vec![UnitQuaternion::identity(); SKELETON_JOINT_COUNT];
        rotations[SKELETON_INDEX[joint::LEFT_FORE_ARM]] = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.5);
        let mut solver = IkSolver::new(&skeleton, config(200, false))
            .with_movable_joints(&[SKELETON_INDEX[joint::LEFT_ARM], SKELETON_INDEX[joint::LEFT_FORE_ARM]]);
        let report = solver.solve(&mut translations, &mut rotations, &[Target::joint(SKELETON_INDEX[joint::LEFT_HAND], goal, 1.0)]);
        prop_assert!(!report.converged && report.residual.is_finite(), "{report:?}");
        let (reached, _) = skeleton.forward_kinematics(&translations, &rotations);
        let arm = reached[SKELETON_INDEX[joint::LEFT_HAND]] - reached[SKELETON_INDEX[joint::LEFT_ARM]];
        prop_assert!((reached[SKELETON_INDEX[joint::LEFT_ARM]] - shoulder).norm() < 1e-12, "the shoulder stays");
        prop_assert!(arm.angle(&(goal - shoulder)).to_degrees() < 0.5, "arm points {:.2} degrees off", arm.angle(&(goal - shoulder)).to_degrees());
        prop_assert!((arm.norm() - reach).abs() < 1e-3 * reach, "the arm is straight");
    }

    #[test]
    fn targets_already_met_take_no_iteration((skeleton, pose, shift) in posed_body()) {
        let root = skeleton.offsets()[0] + shift;
        let goal = positions_of(&skeleton, root, &pose);
        let mut translations = skeleton.offsets().to_vec();
        translations[0] = root;
        let mut rotations = pose.clone();
        let mut solver = IkSolver::new(&skeleton, config(100, true));
        let report = solver.solve(&mut translations, &mut rotations, &all_joint_targets(&goal));
        prop_assert_eq!(report.iterations, 0);
        prop_assert!(report.converged);
        prop_assert_eq!(rotations, pose);
    }
}

#[test]
fn fixed_damping_also_reaches_a_nearby_pose() {
    let skeleton = Body::reference().skeleton();
    let mut pose = vec![UnitQuaternion::identity(); SKELETON_JOINT_COUNT];
    pose[SKELETON_INDEX[joint::LEFT_FORE_ARM]] = UnitQuaternion::from_euler_angles(0.3, 0.2, 0.1);
    pose[SKELETON_INDEX[joint::RIGHT_LEG]] = UnitQuaternion::from_euler_angles(-0.4, 0.0, 0.0);
    let goal = positions_of(&skeleton, skeleton.offsets()[0], &pose);
    let mut translations = skeleton.offsets().to_vec();
    let mut rotations = vec![UnitQuaternion::identity(); SKELETON_JOINT_COUNT];
    let config = IkConfig {
        damping: Damping::Fixed(0.01),
        max_iterations: 100,
        tolerance: 1e-4,
        move_root: false,
    };
    let report = IkSolver::new(&skeleton, config).solve(
        &mut translations,
        &mut rotations,
        &all_joint_targets(&goal),
    );
    assert!(report.converged, "{report:?}");
}
