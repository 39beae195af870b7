//! BVH Euler channels to quaternions and back, for any axis order.
//!
//! A joint's local rotation is the product of its rotation channels in the order listed:
//! `Zrotation Xrotation Yrotation` means `R = Rz * Rx * Ry`, angles in degrees.

use nalgebra::{Matrix3, Unit, UnitQuaternion, Vector3};

fn axis(index: usize) -> Unit<Vector3<f64>> {
    Unit::new_unchecked(Vector3::ith(index, 1.0))
}

/// The product of rotations about `axes` by `degrees`, in order.
pub(crate) fn compose(axes: &[usize], degrees: &[f64]) -> UnitQuaternion<f64> {
    axes.iter()
        .zip(degrees)
        .fold(UnitQuaternion::identity(), |acc, (&a, &d)| {
            acc * UnitQuaternion::from_axis_angle(&axis(a), d.to_radians())
        })
}

/// Angles (degrees) about `axes` whose product is `rotation` (exactly, for three distinct axes;
/// for fewer axes, the part of the rotation those axes can express).
pub(crate) fn decompose(axes: &[usize], rotation: &UnitQuaternion<f64>) -> Vec<f64> {
    match axes.len() {
        0 => Vec::new(),
        1 => {
            // The twist about the one axis: exact when the rotation is about that axis.
            let q = rotation.quaternion();
            let component = q.imag()[axes[0]];
            let mut angle = 2.0 * component.atan2(q.w);
            if angle > std::f64::consts::PI {
                angle -= 2.0 * std::f64::consts::PI;
            } else if angle < -std::f64::consts::PI {
                angle += 2.0 * std::f64::consts::PI;
            }
            vec![angle.to_degrees()]
        }
        2 => {
            // Complete the order with the missing axis; its angle is zero for any rotation the
            // two axes can make, and is dropped.
            let third = 3 - axes[0] - axes[1];
            let mut angles = tait_bryan([axes[0], axes[1], third], rotation);
            angles.truncate(2);
            angles
        }
        _ => tait_bryan([axes[0], axes[1], axes[2]], rotation),
    }
}

/// R = R_i(a) R_j(b) R_k(c) for distinct i, j, k: returns [a, b, c] in degrees, b in [-90, 90].
fn tait_bryan([i, j, k]: [usize; 3], rotation: &UnitQuaternion<f64>) -> Vec<f64> {
    let m: Matrix3<f64> = rotation.to_rotation_matrix().into_inner();
    // +1 for the cyclic orders xyz, yzx, zxy; -1 for the others.
    let sign = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    let sin_b = (sign * m[(i, k)]).clamp(-1.0, 1.0);
    let b = sin_b.asin();
    let (a, c) = if sin_b.abs() < 1.0 - 1e-12 {
        (
            (-sign * m[(j, k)]).atan2(m[(k, k)]),
            (-sign * m[(i, j)]).atan2(m[(i, i)]),
        )
    } else {
        // Gimbal lock: a and c turn about the same axis; put it all in a.
        ((sign * m[(k, j)]).atan2(m[(j, j)]), 0.0)
    };
    vec![a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORDERS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];

    fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
        a.angle_to(b)
    }

    #[test]
    fn decompose_inverts_compose_for_every_order() {
        let angles = [
            [10.0, 20.0, 30.0],
            [-170.0, 80.0, 45.0],
            [0.0, 90.0, 0.0],
            [30.0, -90.0, 60.0],
            [179.0, -1.0, -179.0],
        ];
        for order in ORDERS {
            for degrees in angles {
                let q = compose(&order, &degrees);
                let back = compose(&order, &decompose(&order, &q));
                assert!(angle_between(&q, &back) < 1e-9, "{order:?} {degrees:?}");
            }
        }
    }

    #[test]
    fn matches_known_bvh_convention() {
        // Zrotation 90 then Xrotation 90, applied to +y: Rx takes y to z, Rz leaves z.
        let q = compose(&[2, 0], &[90.0, 90.0]);
        let v = q * Vector3::y();
        assert!((v - Vector3::z()).norm() < 1e-12, "{v}");
    }

    #[test]
    fn fewer_axes_round_trip_their_own_rotations() {
        let q = compose(&[1], &[-135.0]);
        assert!((decompose(&[1], &q)[0] + 135.0).abs() < 1e-9);
        let q = compose(&[2, 0], &[25.0, -70.0]);
        let back = decompose(&[2, 0], &q);
        assert!((back[0] - 25.0).abs() < 1e-9 && (back[1] + 70.0).abs() < 1e-9);
    }
}
