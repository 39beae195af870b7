//! Matrix products over rayon's threads: the output is cut into one block per thread, along
//! its longer side, and each block is one single-threaded matrixmultiply product. A shallow
//! product with a wide output (the dense layer's weight gradient) is cut into blocks of 32
//! rows instead ([`row_blocks`]).
//!
//! Why not matrixmultiply's own `threading`: it packs the left operand on one thread, and
//! the dense layer's left operand is its 236 MB weight. Measured on the project's 2-core
//! machine, the dense forward at batch 32 took 44-45 ms through matrixmultiply's
//! threads and 34-38 ms as two row halves on rayon, each packing its own half. Dot products
//! along the weight's rows, for one or two rows of input (the kinematic optimizer's batch of
//! 1), skip packing altogether: 16-17 ms against 31-34 ms at batch 1.

use ndarray::linalg::general_mat_mul;
use ndarray::{Array2, ArrayView2, ArrayViewMut2, Axis};

use crate::scalar::Scalar;

/// Below this many multiply-adds a product is not worth a second thread.
const SMALL: usize = 1 << 18;

/// `c = alpha a · b + beta c`, the output's blocks on rayon's threads.
pub(crate) fn product_into<T: Scalar>(
    alpha: T,
    a: ArrayView2<'_, T>,
    b: ArrayView2<'_, T>,
    beta: T,
    mut c: ArrayViewMut2<'_, T>,
) {
    assert_eq!(a.ncols(), b.nrows(), "product: inner sizes differ");
    assert_eq!(
        (a.nrows(), b.ncols()),
        c.dim(),
        "product: the output's shape differs"
    );
    // OpenBLAS runs its own threads: one call, not one per rayon thread.
    if cfg!(feature = "openblas") {
        general_mat_mul(alpha, &a, &b, beta, &mut c);
    } else if a.ncols() < SHALLOW && c.ncols() > WIDE {
        row_blocks(alpha, a, b, beta, c);
    } else {
        split(rayon::current_num_threads(), alpha, a, b, beta, c);
    }
}

/// matrixmultiply's depth and column blocks for `f32` (`S_KC`, `S_NC`).
const SHALLOW: usize = 256;
const WIDE: usize = 1024;
/// Output rows per product when the output is wide and the inner size shallow.
const ROW_BLOCK: usize = 32;

/// A shallow product with a wide output (the dense layer's weight gradient: inner size the
/// batch, 32; output 7,680 x 7,685) as products of `ROW_BLOCK` output rows, spread over
/// rayon's threads. matrixmultiply walks the whole output once per column block: on half of
/// that output, each pass wrote 1,024 columns of 3,840 rows, each row on its own pages, with
/// little arithmetic between the writes (most likely waiting on address translation; this
/// VM exposes no TLB counters to check). Blocks of 32 rows write 983 kB of neighbouring
/// memory, at the cost of packing the right operand once per block. Measured on the project's
/// machine (a probe outside the repository and the `train_step` bench): the weight
/// gradient at batch 32 from 57-85 ms to 28-30 ms (a `memset` of the same 236 MB: 16 ms); a
/// training step from 281-310 to 233-249 ms over seven rounds (README).
fn row_blocks<T: Scalar>(
    alpha: T,
    a: ArrayView2<'_, T>,
    b: ArrayView2<'_, T>,
    beta: T,
    c: ArrayViewMut2<'_, T>,
) {
    let m = c.nrows();
    if m <= ROW_BLOCK {
        let mut c = c;
        general_mat_mul(alpha, &a, &b, beta, &mut c);
        return;
    }
    let cut = (m / ROW_BLOCK).div_ceil(2) * ROW_BLOCK;
    let (a_top, a_bottom) = a.split_at(Axis(0), cut);
    let (c_top, c_bottom) = c.split_at(Axis(0), cut);
    rayon::join(
        || row_blocks(alpha, a_top, b, beta, c_top),
        || row_blocks(alpha, a_bottom, b, beta, c_bottom),
    );
}

fn split<T: Scalar>(
    parts: usize,
    alpha: T,
    a: ArrayView2<'_, T>,
    b: ArrayView2<'_, T>,
    beta: T,
    mut c: ArrayViewMut2<'_, T>,
) {
    let (m, n) = c.dim();
    if parts <= 1 || m * n * a.ncols() < SMALL || m.max(n) < 2 {
        general_mat_mul(alpha, &a, &b, beta, &mut c);
        return;
    }
    let first = parts / 2;
    if m >= n {
        let cut = m * first / parts;
        let (a_top, a_bottom) = a.split_at(Axis(0), cut);
        let (c_top, c_bottom) = c.split_at(Axis(0), cut);
        rayon::join(
            || split(first, alpha, a_top, b, beta, c_top),
            || split(parts - first, alpha, a_bottom, b, beta, c_bottom),
        );
    } else {
        let cut = n * first / parts;
        let (b_left, b_right) = b.split_at(Axis(1), cut);
        let (c_left, c_right) = c.split_at(Axis(1), cut);
        rayon::join(
            || split(first, alpha, a, b_left, beta, c_left),
            || split(parts - first, alpha, a, b_right, beta, c_right),
        );
    }
}

/// `a · b`, row-major.
pub(crate) fn product<T: Scalar>(a: ArrayView2<'_, T>, b: ArrayView2<'_, T>) -> Array2<T> {
    let mut c = Array2::zeros((a.nrows(), b.ncols()));
    product_into(T::one(), a, b, T::zero(), c.view_mut());
    c
}

/// Up to this many rows of `x`, [`times_transposed`] with a row-major `w` is dot products
/// along `w`'s rows (one pass over it) instead of a packed product: batch 1, the latent
/// optimizer's.
const GEMV_ROWS: usize = 2;

/// `x · wᵀ` for a short `x` and a large `w` (a dense layer's forward pass, `w (out, in)`; its
/// input gradient, `w` the weight transposed), row-major. Few rows against a row-major `w`:
/// [`rows_times_transposed`]. Otherwise the product written as `(w · xᵀ)ᵀ` into a row-major
/// result: the big matrix as the left operand is twice as fast at small batches.
pub(crate) fn times_transposed<T: Scalar>(x: ArrayView2<'_, T>, w: ArrayView2<'_, T>) -> Array2<T> {
    if x.nrows() <= GEMV_ROWS && w.is_standard_layout() {
        return rows_times_transposed(x, w);
    }
    let mut out = Array2::zeros((x.nrows(), w.nrows()));
    let out_t = out.view_mut().reversed_axes();
    if cfg!(feature = "openblas") || w.nrows() < 2 * WEIGHT_ROW_BLOCK {
        product_into(T::one(), w, x.t(), T::zero(), out_t);
    } else {
        weight_row_blocks(w, x.t(), out_t);
    }
    out
}

/// Rows of the big operand per product in [`weight_row_blocks`]: the paper's dense layer in
/// 16 blocks.
const WEIGHT_ROW_BLOCK: usize = 480;

/// `c = w · xt` as products of [`WEIGHT_ROW_BLOCK`] rows of `w`, taken by rayon's threads as
/// they come free, rather than one half of `w` per thread. A product this size is bound by
/// reading `w` (236 MB for the dense layer) as much as by arithmetic, and on a shared
/// machine one thread's half often ran late while the other waited: measured on a 2-core AMD
/// EPYC, the dense forward at batch 32 took 36-39 ms in blocks of 480 rows
/// against 42-55 ms in halves, over five alternating runs (blocks of 240 or 960 about the
/// same, 1,920 as slow as halves).
fn weight_row_blocks<T: Scalar>(
    w: ArrayView2<'_, T>,
    xt: ArrayView2<'_, T>,
    mut c: ArrayViewMut2<'_, T>,
) {
    use rayon::prelude::*;
    let blocks: Vec<_> = w
        .axis_chunks_iter(Axis(0), WEIGHT_ROW_BLOCK)
        .zip(c.axis_chunks_iter_mut(Axis(0), WEIGHT_ROW_BLOCK))
        .collect();
    blocks
        .into_par_iter()
        .for_each(|(w, mut c)| general_mat_mul(T::one(), &w, &xt, T::zero(), &mut c));
}

/// `x · wᵀ` for a few rows of `x` (`w (out, in)` row-major, as a dense layer holds it): each
/// output a dot product along a row of `w`, rows of `w` on rayon's threads. Reads `w` once,
/// where a product would first copy it into packed panels.
pub(crate) fn rows_times_transposed<T: Scalar>(
    x: ArrayView2<'_, T>,
    w: ArrayView2<'_, T>,
) -> Array2<T> {
    use rayon::prelude::*;
    assert_eq!(x.ncols(), w.ncols(), "rows_times_transposed: widths differ");
    let (rows, outputs) = (x.nrows(), w.nrows());
    let x = x.as_standard_layout();
    let w = w.as_standard_layout();
    let width = w.ncols();
    let (xs, ws) = (
        x.as_slice().expect("standard layout"),
        w.as_slice().expect("standard layout"),
    );
    // out^T (outputs, rows), row by row of w, then turned.
    let mut out_t = vec![T::zero(); outputs * rows];
    const BLOCK: usize = 64;
    out_t
        .par_chunks_mut(BLOCK * rows)
        .zip(ws.par_chunks(BLOCK * width))
        .for_each(|(out, w_rows)| {
            for (w_row, out_row) in w_rows.chunks_exact(width).zip(out.chunks_exact_mut(rows)) {
                for (x_row, o) in xs.chunks_exact(width).zip(out_row.iter_mut()) {
                    *o = dot(w_row, x_row);
                }
            }
        });
    Array2::from_shape_vec((outputs, rows), out_t)
        .expect("sizes")
        .reversed_axes()
        .as_standard_layout()
        .into_owned()
}

/// A dot product in 16 running sums, which the compiler keeps in vector registers.
pub(crate) fn dot<T: Scalar>(a: &[T], b: &[T]) -> T {
    const LANES: usize = 16;
    let mut sums = [T::zero(); LANES];
    let (a_body, b_body) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (a_tail, b_tail) = (a_body.remainder(), b_body.remainder());
    for (x, y) in a_body.zip(b_body) {
        for i in 0..LANES {
            sums[i] += x[i] * y[i];
        }
    }
    let mut total = sums.iter().fold(T::zero(), |s, &v| s + v);
    for (&x, &y) in a_tail.iter().zip(b_tail) {
        total += x * y;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix(rows: usize, cols: usize, seed: u64) -> Array2<f64> {
        let mut rng = crate::Rng::new(seed);
        Array2::from_shape_simple_fn((rows, cols), || rng.normal())
    }

    #[test]
    fn split_products_equal_one_product() {
        // Tall, wide and square outputs, large enough to be split, and a transposed operand;
        // then shallow products with wide outputs, cut into row blocks (rows not a multiple of
        // the block, and fewer than one block).
        for (m, k, n) in [
            (300, 40, 30),
            (30, 40, 300),
            (90, 70, 80),
            (1, 500, 700),
            (100, 7, 1100),
            (20, 32, 1500),
        ] {
            let (a, b) = (matrix(m, k, 1), matrix(k, n, 2));
            let want = a.dot(&b);
            let got = product(a.view(), b.view());
            let bt = b.t().as_standard_layout().into_owned();
            let got_t = product(a.view(), bt.t());
            for (g, w) in got
                .iter()
                .chain(got_t.iter())
                .zip(want.iter().chain(want.iter()))
            {
                assert!((g - w).abs() < 1e-12 * (1.0 + w.abs()), "{g} against {w}");
            }
            let mut c = matrix(m, n, 3);
            let mut want_c = c.clone();
            product_into(2.0, a.view(), b.view(), 0.5, c.view_mut());
            general_mat_mul(2.0, &a, &b, 0.5, &mut want_c);
            for (g, w) in c.iter().zip(&want_c) {
                assert!((g - w).abs() < 1e-12 * (1.0 + w.abs()), "{g} against {w}");
            }
        }
    }

    #[test]
    fn few_rows_times_a_transposed_weight_equal_the_product() {
        for (rows, width, outputs) in [(1, 37, 130), (2, 700, 65), (3, 16, 1)] {
            let (x, w) = (matrix(rows, width, 4), matrix(outputs, width, 5));
            let want = x.dot(&w.t());
            let got = rows_times_transposed(x.view(), w.view());
            assert_eq!(got.dim(), want.dim());
            for (g, v) in got.iter().zip(&want) {
                assert!((g - v).abs() < 1e-12 * (1.0 + v.abs()), "{g} against {v}");
            }
        }
    }

    #[test]
    fn times_transposed_is_the_product_by_either_path() {
        // Few rows against a row-major w (dot products) or a transposed one (the product),
        // and more rows (the product; with 1,000 outputs, in blocks of rows of w).
        for (rows, width, outputs) in [(1, 37, 130), (2, 70, 65), (9, 40, 300), (5, 30, 1000)] {
            let (x, w) = (matrix(rows, width, 6), matrix(outputs, width, 7));
            let want = x.dot(&w.t());
            let wt = w.t().as_standard_layout().into_owned();
            for got in [
                times_transposed(x.view(), w.view()),
                times_transposed(x.view(), wt.t()),
            ] {
                assert!(got.is_standard_layout());
                assert_eq!(got.dim(), want.dim());
                for (g, v) in got.iter().zip(&want) {
                    assert!((g - v).abs() < 1e-12 * (1.0 + v.abs()), "{g} against {v}");
                }
            }
        }
    }
}
