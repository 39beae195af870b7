//! A dense Cholesky solve for the normal equations, in place and without allocation.
//!
//! The systems here are small (3 unknowns per moving joint, at most a few hundred) and solved
//! thousands of times a second, so a plain row-major kernel on reused buffers beats building
//! a matrix type for each solve.

/// Solves `A x = b` for symmetric positive definite `A` (row-major `n x n`; only the lower
/// triangle is read, and overwritten by the Cholesky factor), leaving `x` in `b`.
///
/// `first[i]` is the column of row i's first entry that may be non-zero (its envelope): entries
/// left of it are taken as zero and never read. Cholesky keeps zeros left of the envelope, so
/// for IK, where columns are ordered children first and a joint only couples to the joints
/// above and below it, the factor costs a fraction of a dense one. Pass all zeros for a dense
/// matrix. Returns false when `A` is not positive definite (`b` is then unspecified).
pub(crate) fn solve_in_place(a: &mut [f64], n: usize, first: &[usize], b: &mut [f64]) -> bool {
    debug_assert!(a.len() >= n * n && b.len() >= n && first.len() >= n);
    for i in 0..n {
        let row_i = i * n;
        for j in first[i]..=i {
            let row_j = j * n;
            let start = first[i].max(first[j]);
            let mut value = a[row_i + j];
            for k in start..j {
                value -= a[row_i + k] * a[row_j + k];
            }
            if j < i {
                a[row_i + j] = value / a[row_j + j];
            } else {
                if !(value > 0.0 && value.is_finite()) {
                    return false;
                }
                a[row_i + i] = value.sqrt();
            }
        }
    }
    // L y = b, then L^T x = y.
    for i in 0..n {
        let mut value = b[i];
        for k in first[i]..i {
            value -= a[i * n + k] * b[k];
        }
        b[i] = value / a[i * n + i];
    }
    for i in (0..n).rev() {
        b[i] /= a[i * n + i];
        let value = b[i];
        for k in first[i]..i {
            b[k] -= a[i * n + k] * value;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_known_system() {
        // A = M M^T + I for a fixed M, x known.
        let m = [[1.0, 2.0, 0.5], [0.0, 1.0, -1.0], [3.0, 0.0, 1.0]];
        let mut a = vec![0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                a[i * 3 + j] =
                    (0..3).map(|k| m[i][k] * m[j][k]).sum::<f64>() + f64::from(u8::from(i == j));
            }
        }
        let x = [1.0, -2.0, 0.25];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a[i * 3 + j] * x[j]).sum())
            .collect();
        assert!(solve_in_place(&mut a, 3, &[0; 3], &mut b));
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn an_envelope_gives_the_dense_answer() {
        // Arrow matrix: rows 0..3 couple only to themselves and to row 3 (as limbs to a root).
        let n = 4;
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = 4.0 + i as f64;
            a[3 * n + i] = 1.0 + 0.5 * i as f64;
            a[i * n + 3] = a[3 * n + i];
        }
        a[15] = 10.0;
        let x = [0.5, -1.0, 2.0, 0.25];
        let b: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| a[i * n + j] * x[j]).sum())
            .collect();
        let (mut dense, mut sparse) = (a.clone(), a.clone());
        let (mut b_dense, mut b_sparse) = (b.clone(), b.clone());
        assert!(solve_in_place(&mut dense, n, &[0; 4], &mut b_dense));
        assert!(solve_in_place(&mut sparse, n, &[0, 1, 2, 0], &mut b_sparse));
        for i in 0..n {
            assert!((b_dense[i] - x[i]).abs() < 1e-12 && (b_sparse[i] - x[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn refuses_a_matrix_that_is_not_positive_definite() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        let mut b = vec![1.0, 1.0];
        assert!(!solve_in_place(&mut a, 2, &[0; 2], &mut b));
    }
}
