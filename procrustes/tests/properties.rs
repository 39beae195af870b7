//! What the answer must satisfy, on random points, weights and transforms.

use mocap_procrustes::nalgebra::{Rotation3, Vector3};
use mocap_procrustes::*;
use proptest::prelude::*;

fn point() -> impl Strategy<Value = Vector3<f64>> {
    prop::array::uniform3(-100.0..100.0f64).prop_map(Vector3::from)
}

fn rotation() -> impl Strategy<Value = Rotation3<f64>> {
    prop::array::uniform3(-3.1..3.1f64).prop_map(|[r, p, y]| Rotation3::from_euler_angles(r, p, y))
}

/// 4 to 30 points spread out in 3D (not nearly collinear), with weights of 0.1 to 10.
fn cloud() -> impl Strategy<Value = (Vec<Vector3<f64>>, Vec<f64>)> {
    (4usize..30)
        .prop_flat_map(|n| {
            (
                prop::collection::vec(point(), n),
                prop::collection::vec(0.1..10.0f64, n),
            )
        })
        .prop_filter("spread in three directions", |(p, _)| {
            let mean = p.iter().sum::<Vector3<f64>>() / p.len() as f64;
            let c = p.iter().fold(nalgebra::Matrix3::zeros(), |acc, x| {
                acc + (x - mean) * (x - mean).transpose()
            });
            c.symmetric_eigenvalues().min() > 10.0 * p.len() as f64
        })
}

fn rotation_error(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    (a.matrix() - b.matrix()).norm()
}

/// Horn's closed-form solution (Horn 1987, "Closed-form solution of absolute orientation
/// using unit quaternions", with weights), written here from the paper and sharing no code with
/// the crate, which goes through an SVD of the cross-covariance instead.
struct Horn {
    rotation: Rotation3<f64>,
    /// `q_mean - R p_mean`: the rigid answer's translation.
    rigid_translation: Vector3<f64>,
    /// The least-squares scale for that rotation: `sum w (R dp).dq / sum w |dp|^2`.
    scale: f64,
    /// `q_mean - scale R p_mean`.
    similarity_translation: Vector3<f64>,
    /// The gap between N's two largest eigenvalues over the largest's magnitude: small when
    /// the best rotation is nearly not unique.
    gap: f64,
}

fn horn(p: &[Vector3<f64>], q: &[Vector3<f64>], w: &[f64]) -> Horn {
    let total: f64 = w.iter().sum();
    let mean = |v: &[Vector3<f64>]| {
        v.iter()
            .zip(w)
            .fold(Vector3::zeros(), |acc, (x, wi)| acc + *x * *wi)
            / total
    };
    let (pm, qm) = (mean(p), mean(q));
    // s[a][b] = sum w dp_a dq_b, by plain loops.
    let mut s = [[0.0; 3]; 3];
    let mut spread = 0.0;
    for ((x, y), wi) in p.iter().zip(q).zip(w) {
        let (dp, dq) = (x - pm, y - qm);
        for a in 0..3 {
            for b in 0..3 {
                s[a][b] += wi * dp[a] * dq[b];
            }
        }
        spread += wi * dp.norm_squared();
    }
    let [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]] = s;
    #[rustfmt::skip]
    let n = nalgebra::Matrix4::new(
        xx + yy + zz, yz - zy, zx - xz, xy - yx,
        yz - zy, xx - yy - zz, xy + yx, zx + xz,
        zx - xz, xy + yx, -xx + yy - zz, yz + zy,
        xy - yx, zx + xz, yz + zy, -xx - yy + zz,
    );
    let eigen = n.symmetric_eigen();
    let mut order: Vec<usize> = (0..4).collect();
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let top = eigen.eigenvectors.column(order[0]);
    let quaternion = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        top[0], top[1], top[2], top[3],
    ));
    let rotation = quaternion.to_rotation_matrix();
    let (largest, second) = (eigen.eigenvalues[order[0]], eigen.eigenvalues[order[1]]);
    let aligned: f64 = p
        .iter()
        .zip(q)
        .zip(w)
        .map(|((x, y), wi)| wi * (rotation * (x - pm)).dot(&(y - qm)))
        .sum();
    let scale = aligned / spread;
    Horn {
        rotation,
        rigid_translation: qm - rotation * pm,
        scale,
        similarity_translation: qm - scale * (rotation * pm),
        gap: (largest - second) / largest.abs().max(1e-300),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn a_known_similarity_is_recovered(
        (p, w) in cloud(), r in rotation(), t in point(), alpha in 0.2..5.0f64,
    ) {
        let q: Vec<_> = p.iter().map(|x| alpha * (r * x) + t).collect();
        let found = paper_scale(&p, &q, &w).unwrap();
        prop_assert!(rotation_error(&found.rigid.rotation, &r) < 1e-9);
        prop_assert!((found.alpha - alpha).abs() < 1e-9 * alpha);
        for (x, y) in p.iter().zip(&q) {
            prop_assert!((found.apply(x) - y).norm() < 1e-8);
        }
        let u = umeyama(&p, &q, &w).unwrap();
        prop_assert!(rotation_error(&u.rotation, &r) < 1e-9);
        prop_assert!((u.scale - alpha).abs() < 1e-9 * alpha);
        prop_assert!((u.translation - t).norm() < 1e-7);
    }

    #[test]
    fn every_answer_is_horns_quaternion_solution_on_noisy_points(
        (p, w) in cloud(), r in rotation(), t in point(), alpha in 0.2..5.0f64,
        noise in prop::collection::vec(prop::array::uniform3(-1.0..1.0f64), 30),
        amplitude in 0.0..20.0f64, mirrored in any::<bool>(),
    ) {
        // Targets no similarity reaches exactly: noise up to 20 units, or a mirror image.
        let q: Vec<_> = p.iter().zip(&noise).map(|(x, n)| {
            let y = alpha * (r * x) + t + amplitude * Vector3::from(*n);
            if mirrored { Vector3::new(-y.x, y.y, y.z) } else { y }
        }).collect();
        let horn = horn(&p, &q, &w);
        // Where the best rotation is nearly not unique, no solver's answer is well defined.
        prop_assume!(horn.gap > 1e-3);
        let found = rigid(&p, &q, &w).unwrap();
        prop_assert!(rotation_error(&found.rotation, &horn.rotation) < 1e-7,
            "rotation differs by {}", rotation_error(&found.rotation, &horn.rotation));
        prop_assert!((found.translation - horn.rigid_translation).norm() < 1e-6);
        let scaled = paper_scale(&p, &q, &w).unwrap();
        prop_assert!((scaled.alpha - horn.scale).abs() < 1e-9 * horn.scale.abs().max(1.0),
            "paper's scale {} against {}", scaled.alpha, horn.scale);
        for x in &p {
            let want = horn.scale * (horn.rotation * x) + horn.similarity_translation;
            prop_assert!((scaled.apply(x) - want).norm() < 1e-6);
        }
        let similarity = umeyama(&p, &q, &w).unwrap();
        prop_assert!(rotation_error(&similarity.rotation, &horn.rotation) < 1e-7);
        prop_assert!((similarity.scale - horn.scale).abs() < 1e-9 * horn.scale.abs().max(1.0));
        prop_assert!((similarity.translation - horn.similarity_translation).norm() < 1e-6);
    }

    #[test]
    fn rotations_are_proper_even_for_mirrored_targets((p, w) in cloud(), r in rotation()) {
        // A mirror image has no rotation onto it; the answer must still be a rotation.
        let q: Vec<_> = p.iter().map(|x| { let y = r * x; Vector3::new(-y.x, y.y, y.z) }).collect();
        let found = rigid(&p, &q, &w).unwrap();
        let m = found.rotation.matrix();
        prop_assert!((m.determinant() - 1.0).abs() < 1e-9);
        prop_assert!((m * m.transpose() - nalgebra::Matrix3::identity()).norm() < 1e-9);
    }

    #[test]
    fn noise_lowers_accuracy_smoothly(
        (p, w) in cloud(), r in rotation(), alpha in 0.5..2.0f64,
        noise in prop::collection::vec(prop::array::uniform3(-1.0..1.0f64), 30),
        amplitude in 0.0..1.0f64,
    ) {
        let q: Vec<_> = p.iter().zip(&noise)
            .map(|(x, n)| alpha * (r * x) + amplitude * Vector3::from(*n)).collect();
        let found = paper_scale(&p, &q, &w).unwrap();
        // Points span tens of units, so an error of the noise's size moves the answer by
        // about amplitude / spread: bounded, and zero without noise.
        prop_assert!(rotation_error(&found.rigid.rotation, &r) <= 0.2 * amplitude + 1e-9);
        prop_assert!((found.alpha - alpha).abs() <= 0.2 * amplitude + 1e-9);
    }

    #[test]
    fn permuting_points_with_their_weights_changes_nothing(
        (p, w) in cloud(), r in rotation(), t in point(), seed in any::<u64>(),
    ) {
        let q: Vec<_> = p.iter().map(|x| 1.3 * (r * x) + t + Vector3::new(x.y.sin(), 0.0, x.x.cos())).collect();
        let mut order: Vec<usize> = (0..p.len()).collect();
        // A seeded Fisher-Yates shuffle.
        let mut state = seed | 1;
        for i in (1..order.len()).rev() {
            state ^= state << 13; state ^= state >> 7; state ^= state << 17;
            order.swap(i, (state % (i as u64 + 1)) as usize);
        }
        let pick = |v: &[Vector3<f64>]| order.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let wp: Vec<f64> = order.iter().map(|&i| w[i]).collect();
        let a = paper_scale(&p, &q, &w).unwrap();
        let b = paper_scale(&pick(&p), &pick(&q), &wp).unwrap();
        prop_assert!(rotation_error(&a.rigid.rotation, &b.rigid.rotation) < 1e-9);
        prop_assert!((a.alpha - b.alpha).abs() < 1e-9);
        prop_assert!((a.rigid.translation - b.rigid.translation).norm() < 1e-7);
    }

    #[test]
    fn scaling_all_weights_changes_nothing((p, w) in cloud(), r in rotation(), factor in 1e-3..1e3f64) {
        let q: Vec<_> = p.iter().map(|x| 0.7 * (r * x) + Vector3::new(x.z.sin(), x.x.cos(), 1.0)).collect();
        let scaled: Vec<f64> = w.iter().map(|v| v * factor).collect();
        let a = paper_scale(&p, &q, &w).unwrap();
        let b = paper_scale(&p, &q, &scaled).unwrap();
        prop_assert!(rotation_error(&a.rigid.rotation, &b.rigid.rotation) < 1e-9);
        prop_assert!((a.alpha - b.alpha).abs() < 1e-9);
        prop_assert!((a.rigid.translation - b.rigid.translation).norm() < 1e-7);
    }

    #[test]
    fn a_zero_weight_outlier_changes_nothing((p, w) in cloud(), r in rotation(), outlier in point(), far in point()) {
        let q: Vec<_> = p.iter().map(|x| 2.0 * (r * x)).collect();
        let a = paper_scale(&p, &q, &w).unwrap();
        let (mut p2, mut q2, mut w2) = (p.clone(), q.clone(), w.clone());
        p2.push(outlier * 100.0);
        q2.push(far * -100.0);
        w2.push(0.0);
        let b = paper_scale(&p2, &q2, &w2).unwrap();
        prop_assert!(rotation_error(&a.rigid.rotation, &b.rigid.rotation) < 1e-9);
        prop_assert!((a.alpha - b.alpha).abs() < 1e-9);
    }

    #[test]
    fn residual_is_never_above_the_identity_transform(
        p in prop::collection::vec(point(), 3..20),
        q_seed in prop::collection::vec(point(), 20),
        w_seed in prop::collection::vec(0.0..5.0f64, 20),
    ) {
        let q = &q_seed[..p.len()];
        let mut w = w_seed[..p.len()].to_vec();
        w[0] = 1.0; w[1] = 1.0; w[2] = 1.0;
        let Ok(found) = rigid(&p, q, &w) else { return Ok(()); };
        let identity = weighted_residual(&p, q, &w, |x| *x);
        let fitted = weighted_residual(&p, q, &w, |x| found.apply(x));
        prop_assert!(fitted <= identity * (1.0 + 1e-12) + 1e-9);
        let similarity = umeyama(&p, q, &w).unwrap();
        prop_assert!(weighted_residual(&p, q, &w, |x| similarity.apply(x)) <= fitted * (1.0 + 1e-12) + 1e-9);
    }
}

#[test]
fn inputs_without_an_answer_are_errors() {
    let p = vec![
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
    ];
    let q = p.clone();
    assert!(matches!(
        rigid(&p, &q[..2], &[1.0; 3]),
        Err(ProcrustesError::CountMismatch { .. })
    ));
    assert_eq!(
        rigid(&p, &q, &[1.0, 1.0, 0.0]),
        Err(ProcrustesError::TooFewPoints(2))
    );
    assert_eq!(
        rigid(&p, &q, &[1.0, -1.0, 1.0]),
        Err(ProcrustesError::BadValue { index: 1 })
    );
    assert_eq!(
        rigid(&p, &q, &[1.0, f64::NAN, 1.0]),
        Err(ProcrustesError::BadValue { index: 1 })
    );
    let mut bad = p.clone();
    bad[2].x = f64::INFINITY;
    assert_eq!(
        rigid(&bad, &q, &[1.0; 3]),
        Err(ProcrustesError::BadValue { index: 2 })
    );
    let same = vec![Vector3::new(1.0, 2.0, 3.0); 3];
    assert_eq!(
        rigid(&same, &q, &[1.0; 3]),
        Err(ProcrustesError::Coincident("source"))
    );
    assert_eq!(
        rigid(&p, &same, &[1.0; 3]),
        Err(ProcrustesError::Coincident("target"))
    );
}

#[test]
fn collinear_points_give_the_shortest_rotation_between_their_lines() {
    let p: Vec<_> = (0..5).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
    let q: Vec<_> = (0..5)
        .map(|i| Vector3::new(0.0, 2.0 * i as f64, 0.0))
        .collect();
    let w = [1.0; 5];
    let found = paper_scale(&p, &q, &w).unwrap();
    let expected = Rotation3::rotation_between(&Vector3::x(), &Vector3::y()).unwrap();
    assert!(rotation_error(&found.rigid.rotation, &expected) < 1e-12);
    assert!((found.alpha - 2.0).abs() < 1e-12);
    // Deterministic: the same input gives the same bits.
    assert_eq!(found, paper_scale(&p, &q, &w).unwrap());
}
