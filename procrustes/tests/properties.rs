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
        // The paper's two steps and Umeyama's closed form agree.
        prop_assert!((u.scale - found.alpha).abs() < 1e-12 * alpha);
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
