//! Convolution over time as one matrix product (im2col + GEMM).
//!
//! For input `(batch, frames, in)` and kernel `k` (same padding `k / 2`), row `b * frames + t`
//! of the column matrix holds the `k` input frames `t - k/2 ..= t + k/2` one after another
//! (zeros past either end), so a row is `k` contiguous copies of input frames. The weight
//! matrix `(k * in, out)` is PyTorch's `(out, in, k)` weight reordered to match; it is small
//! (at most 1.8 k x 256 here) and rebuilt on every call rather than kept in a second layout.

use crate::scalar::Scalar;
use ndarray::{Array2, Array3, ArrayView2, ArrayView3, Axis, Slice};

// Slices by `slice_axis`: ndarray's `s!` macro allows unsafe code inside, which the
// workspace forbids outright.

/// The column matrix `(batch * frames, kernel * in)` of `x (batch, frames, in)`.
pub(crate) fn im2col<T: Scalar>(x: ArrayView3<'_, T>, kernel: usize) -> Array2<T> {
    let (batch, frames, channels) = x.dim();
    let pad = kernel / 2;
    let mut columns = Array2::<T>::zeros((batch * frames, kernel * channels));
    for b in 0..batch {
        for t in 0..frames {
            let mut row = columns.row_mut(b * frames + t);
            for j in 0..kernel {
                let Some(source) = (t + j).checked_sub(pad).filter(|&f| f < frames) else {
                    continue;
                };
                row.slice_axis_mut(Axis(0), Slice::from(j * channels..(j + 1) * channels))
                    .assign(&x.index_axis(Axis(0), b).index_axis(Axis(0), source));
            }
        }
    }
    columns
}

/// Adds the column gradient back onto the input frames it was copied from.
pub(crate) fn col2im<T: Scalar>(
    columns: ArrayView2<'_, T>,
    batch: usize,
    frames: usize,
    channels: usize,
) -> Array3<T> {
    let kernel = columns.ncols() / channels;
    let pad = kernel / 2;
    let mut x = Array3::<T>::zeros((batch, frames, channels));
    for b in 0..batch {
        for t in 0..frames {
            let row = columns.row(b * frames + t);
            for j in 0..kernel {
                let Some(source) = (t + j).checked_sub(pad).filter(|&f| f < frames) else {
                    continue;
                };
                let mut target = x.index_axis_mut(Axis(0), b);
                let mut target = target.index_axis_mut(Axis(0), source);
                target += &row.slice_axis(Axis(0), Slice::from(j * channels..(j + 1) * channels));
            }
        }
    }
    x
}

/// PyTorch's weight `(out, in, k)` as the `(k * in, out)` matrix the columns multiply.
pub(crate) fn weight_matrix<T: Scalar>(w: ArrayView3<'_, T>) -> Array2<T> {
    let (out, channels, kernel) = w.dim();
    let mut matrix = Array2::<T>::zeros((kernel * channels, out));
    for o in 0..out {
        for c in 0..channels {
            for j in 0..kernel {
                matrix[(j * channels + c, o)] = w[(o, c, j)];
            }
        }
    }
    matrix
}

/// The inverse of [`weight_matrix`]: a `(k * in, out)` matrix back to `(out, in, k)`.
pub(crate) fn weight_from_matrix<T: Scalar>(
    matrix: ArrayView2<'_, T>,
    (out, channels, kernel): (usize, usize, usize),
) -> Array3<T> {
    Array3::from_shape_fn((out, channels, kernel), |(o, c, j)| {
        matrix[(j * channels + c, o)]
    })
}
