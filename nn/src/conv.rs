//! Convolution over time as one matrix product (im2col + GEMM).
//!
//! For input `(batch, frames, in)` and kernel `k` (same padding `k / 2`), row `b * frames + t`
//! of the column matrix holds, channel by channel, the `k` values of frames
//! `t - k/2 ..= t + k/2` (zeros past either end): column `c * k + j`. That is the order of
//! PyTorch's weight `(out, in, k)` seen as an `(out, in * k)` matrix, so the product takes the
//! weight as stored (transposed in place, no copy) and its gradient comes out in that layout.
//! Each row is gathered tap by tap: tap `j` of output frame `t` is input frame `t + j - k/2`,
//! whose channels go to every `k`-th place of the row.

use crate::scalar::Scalar;
use ndarray::{Array2, Array3, ArrayView2, ArrayView3};

/// The column matrix `(batch * frames, in * kernel)` of `x (batch, frames, in)`, one window
/// per rayon task.
pub(crate) fn im2col<T: Scalar>(x: ArrayView3<'_, T>, kernel: usize) -> Array2<T> {
    use rayon::prelude::*;
    let (batch, frames, channels) = x.dim();
    let pad = kernel / 2;
    let x = x.as_standard_layout();
    let source = x.as_slice().expect("standard layout");
    let width = channels * kernel;
    // Zeros where a tap falls past either end of the window.
    let mut columns = vec![T::zero(); batch * frames * width];
    columns
        .par_chunks_mut(frames * width)
        .zip(source.par_chunks(frames * channels))
        .for_each(|(rows, window)| {
            for (t, row) in rows.chunks_exact_mut(width).enumerate() {
                // Tap j reads frame t + j - pad, where that is inside the window; its values
                // go to every kernel-th place of the row, channel c's at c * kernel + j.
                for j in pad.saturating_sub(t)..kernel.min(frames + pad - t) {
                    let frame = &window[(t + j - pad) * channels..][..channels];
                    for (taps, &value) in row.chunks_exact_mut(kernel).zip(frame) {
                        taps[j] = value;
                    }
                }
            }
        });
    Array2::from_shape_vec((batch * frames, width), columns).expect("sizes")
}

/// Adds the column gradient back onto the input frames it was copied from, one window per
/// rayon task. Each input value sums its taps in order of the output frame that read it, as a
/// loop over the whole matrix would.
pub(crate) fn col2im<T: Scalar>(
    columns: ArrayView2<'_, T>,
    batch: usize,
    frames: usize,
    channels: usize,
) -> Array3<T> {
    use rayon::prelude::*;
    let kernel = columns.ncols() / channels;
    let pad = kernel / 2;
    let width = channels * kernel;
    let columns = columns.as_standard_layout();
    let source = columns.as_slice().expect("standard layout");
    let mut gradient = vec![T::zero(); batch * frames * channels];
    gradient
        .par_chunks_mut(frames * channels)
        .zip(source.par_chunks(frames * width))
        .for_each(|(window, rows)| {
            for (t, row) in rows.chunks_exact(width).enumerate() {
                for j in pad.saturating_sub(t)..kernel.min(frames + pad - t) {
                    let frame = &mut window[(t + j - pad) * channels..][..channels];
                    for (value, taps) in frame.iter_mut().zip(row.chunks_exact(kernel)) {
                        *value += taps[j];
                    }
                }
            }
        });
    Array3::from_shape_vec((batch, frames, channels), gradient).expect("sizes")
}

/// PyTorch's weight `(out, in, k)` as the `(out, in * k)` matrix it is in memory.
pub(crate) fn weight_rows<'a, T: Scalar>(w: ArrayView3<'a, T>) -> ArrayView2<'a, T> {
    let (out, channels, kernel) = w.dim();
    w.into_shape_with_order((out, channels * kernel))
        .expect("weights are row-major")
}
