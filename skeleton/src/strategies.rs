//! proptest strategies for random bodies, skeletons and poses (feature `proptest`), shared
//! with the crates that build on this one (mocap-ik's property tests use them).

use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;

use crate::{Body, JOINT_COUNT, Skeleton};

/// A rotation by up to `max_degrees` about a random axis.
pub fn rotation(max_degrees: f64) -> impl Strategy<Value = UnitQuaternion<f64>> {
    (
        prop::array::uniform3(-1.0..1.0f64),
        -max_degrees..=max_degrees,
    )
        .prop_map(|(axis, degrees)| {
            let axis = Vector3::from(axis);
            match nalgebra::Unit::try_new(axis, 1e-6) {
                Some(axis) => UnitQuaternion::from_axis_angle(&axis, degrees.to_radians()),
                None => UnitQuaternion::identity(),
            }
        })
}

/// The reference body with every bone scaled by its own factor in `0.5..2.0`.
pub fn body() -> impl Strategy<Value = Body> {
    prop::array::uniform21(0.5..2.0f64).prop_map(|factors| {
        let reference = Body::reference();
        let lengths: [f64; JOINT_COUNT] = std::array::from_fn(|j| reference.length(j) * factors[j]);
        Body::from_lengths(lengths)
    })
}

/// Local rotations of a pose of `joints` joints, each up to `max_degrees`.
pub fn pose(joints: usize, max_degrees: f64) -> impl Strategy<Value = Vec<UnitQuaternion<f64>>> {
    prop::collection::vec(rotation(max_degrees), joints)
}

/// A random skeleton of 2 to `max_joints` joints in depth-first order, offsets of
/// 1 to 40 units in random directions, standard channel layout.
pub fn skeleton(max_joints: usize) -> impl Strategy<Value = Skeleton> {
    prop::collection::vec(
        (
            any::<prop::sample::Index>(),
            prop::array::uniform3(-1.0..1.0f64),
            1.0..40.0f64,
        ),
        1..max_joints.max(2),
    )
    .prop_map(|specs| {
        let mut names = vec!["root".to_string()];
        let mut parents = vec![None];
        let mut offsets = vec![Vector3::zeros()];
        // Parents are picked on the current path from the root, so the order is depth-first.
        let mut path = vec![0usize];
        for (i, (parent, direction, length)) in specs.into_iter().enumerate() {
            let direction = Vector3::from(direction);
            let direction = if direction.norm() > 1e-3 {
                direction.normalize()
            } else {
                Vector3::y()
            };
            names.push(format!("joint{}", i + 1));
            path.truncate(parent.index(path.len()) + 1);
            parents.push(path.last().copied());
            path.push(i + 1);
            offsets.push(direction * length);
        }
        let n = names.len();
        Skeleton::new(names, parents, offsets, vec![None; n], vec![Vec::new(); n])
            .with_standard_layout()
    })
}
