//! Convolution over time as one matrix product (im2col + GEMM).
//!
//! For input `(batch, frames, in)` and kernel `k` (same padding `k / 2`), row `b * frames + t`
//! of the column matrix holds, channel by channel, the `k` values of frames
//! `t - k/2 ..= t + k/2` (zeros past either end): column `c * k + j`. That is the order of
//! PyTorch's weight `(out, in, k)` seen as an `(out, in * k)` matrix, so the product takes the
//! weight as stored (transposed in place, no copy) and its gradient comes out in that layout.
//! The rows are gathered from the input transposed to `(batch, in, frames)`, where each
//! channel's `k` frames lie side by side.

use crate::scalar::Scalar;
use ndarray::{Array2, Array3, ArrayView2, ArrayView3};

// Plain slices rather than ndarray's `s!` macro, whose expansion allows unsafe code, which
// the workspace forbids outright.

/// The column matrix `(batch * frames, in * kernel)` of `x (batch, frames, in)`.
pub(crate) fn im2col<T: Scalar>(x: ArrayView3<'_, T>, kernel: usize) -> Array2<T> {
    let (batch, frames, channels) = x.dim();
    let pad = kernel / 2;
    // (batch, in, frames), row-major: each channel's frames contiguous.
    let by_channel = x.permuted_axes([0, 2, 1]).as_standard_layout().into_owned();
    let source = by_channel.as_slice().expect("standard layout");
    let mut columns = Array2::<T>::zeros((batch * frames, channels * kernel));
    let out = columns.as_slice_mut().expect("standard layout");
    for b in 0..batch {
        for t in 0..frames {
            let row = &mut out[(b * frames + t) * channels * kernel..][..channels * kernel];
            // Kernel taps j with a frame t + j - pad inside the clip.
            let first = pad.saturating_sub(t);
            let last = (frames + pad - t).min(kernel);
            for c in 0..channels {
                let frames_of_c = &source[(b * channels + c) * frames..][..frames];
                let taps = &mut row[c * kernel..][..kernel];
                taps[first..last].copy_from_slice(&frames_of_c[t + first - pad..t + last - pad]);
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
    let columns = columns.as_standard_layout();
    let source = columns.as_slice().expect("standard layout");
    let mut by_channel = Array3::<T>::zeros((batch, channels, frames));
    let target = by_channel.as_slice_mut().expect("standard layout");
    for b in 0..batch {
        for t in 0..frames {
            let row = &source[(b * frames + t) * channels * kernel..][..channels * kernel];
            let first = pad.saturating_sub(t);
            let last = (frames + pad - t).min(kernel);
            for c in 0..channels {
                let frames_of_c = &mut target[(b * channels + c) * frames..][..frames];
                let taps = &row[c * kernel..][..kernel];
                for (out, &g) in frames_of_c[t + first - pad..t + last - pad]
                    .iter_mut()
                    .zip(&taps[first..last])
                {
                    *out += g;
                }
            }
        }
    }
    by_channel
        .permuted_axes([0, 2, 1])
        .as_standard_layout()
        .into_owned()
}

/// PyTorch's weight `(out, in, k)` as the `(out, in * k)` matrix it is in memory.
pub(crate) fn weight_rows<'a, T: Scalar>(w: ArrayView3<'a, T>) -> ArrayView2<'a, T> {
    let (out, channels, kernel) = w.dim();
    w.into_shape_with_order((out, channels * kernel))
        .expect("weights are row-major")
}
