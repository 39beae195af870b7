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
    im2col_taps(x, -((kernel / 2) as isize), kernel)
}

/// The column matrix whose row `t` holds, channel by channel, frames `t + first ..
/// t + first + taps` of its window (zeros past either end).
pub(crate) fn im2col_taps<T: Scalar>(x: ArrayView3<'_, T>, first: isize, taps: usize) -> Array2<T> {
    use rayon::prelude::*;
    let (batch, frames, channels) = x.dim();
    let x = x.as_standard_layout();
    let source = x.as_slice().expect("standard layout");
    let width = channels * taps;
    // Zeros where a tap falls past either end of the window.
    let mut columns = vec![T::zero(); batch * frames * width];
    columns
        .par_chunks_mut(frames * width)
        .zip(source.par_chunks(frames * channels))
        .for_each(|(rows, window)| {
            for (t, row) in rows.chunks_exact_mut(width).enumerate() {
                // Tap j reads frame t + first + j, where that is inside the window; its values
                // go to every taps-th place of the row, channel c's at c * taps + j.
                for (j, s) in tap_frames(t, first, taps, frames) {
                    let frame = &window[s * channels..][..channels];
                    for (row_taps, &value) in row.chunks_exact_mut(taps).zip(frame) {
                        row_taps[j] = value;
                    }
                }
            }
        });
    Array2::from_shape_vec((batch * frames, width), columns).expect("sizes")
}

/// The taps `j` of output row `t` whose frame `t + first + j` lies in `0..frames`, with it.
fn tap_frames(
    t: usize,
    first: isize,
    taps: usize,
    frames: usize,
) -> impl Iterator<Item = (usize, usize)> {
    (0..taps).filter_map(move |j| {
        let s = t as isize + first + j as isize;
        (0..frames as isize).contains(&s).then_some((j, s as usize))
    })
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
    let kernel = columns.ncols() / channels;
    col2im_taps(columns, batch, frames, channels, -((kernel / 2) as isize))
}

/// [`col2im`] of a column matrix made by [`im2col_taps`] with `first`.
pub(crate) fn col2im_taps<T: Scalar>(
    columns: ArrayView2<'_, T>,
    batch: usize,
    frames: usize,
    channels: usize,
    first: isize,
) -> Array3<T> {
    use rayon::prelude::*;
    let taps = columns.ncols() / channels;
    let width = channels * taps;
    let columns = columns.as_standard_layout();
    let source = columns.as_slice().expect("standard layout");
    let mut gradient = vec![T::zero(); batch * frames * channels];
    gradient
        .par_chunks_mut(frames * channels)
        .zip(source.par_chunks(frames * width))
        .for_each(|(window, rows)| {
            for (t, row) in rows.chunks_exact(width).enumerate() {
                for (j, s) in tap_frames(t, first, taps, frames) {
                    let frame = &mut window[s * channels..][..channels];
                    for (value, row_taps) in frame.iter_mut().zip(row.chunks_exact(taps)) {
                        *value += row_taps[j];
                    }
                }
            }
        });
    Array3::from_shape_vec((batch, frames, channels), gradient).expect("sizes")
}

/// A convolution of kernel `k` over `x` upsampled by 2 (each frame twice) is, on `x` itself,
/// one product with this weight: output frame `2t + r` reads upsampled frames
/// `2t + r + j - k/2`, which are frames `t + (r + j - k/2) div 2` of `x`, so its taps fold
/// onto the offsets [`upsampled_first`] `..` that plus [`upsampled_taps`] (5 for k = 7),
/// summed where two land on one frame. Rows `r * out + o`; columns as [`im2col_taps`]'s.
pub(crate) fn upsampled_weight<T: Scalar>(w: ArrayView3<'_, T>) -> Array2<T> {
    let (out, channels, kernel) = w.dim();
    let taps = upsampled_taps(kernel);
    let w = w.as_standard_layout();
    let source = w.as_slice().expect("standard layout");
    let mut folded = vec![T::zero(); 2 * out * channels * taps];
    let landings = [folded_taps(0, kernel), folded_taps(1, kernel)];
    // Row r * out + o of the folded weight, channel c's taps, from w[o, c, ..].
    for (row, folded_row) in folded.chunks_exact_mut(channels * taps).enumerate() {
        let (r, o) = (row / out, row % out);
        for (out_taps, kernel_taps) in folded_row
            .chunks_exact_mut(taps)
            .zip(source[o * channels * kernel..][..channels * kernel].chunks_exact(kernel))
        {
            for (&tap, &value) in landings[r].iter().zip(kernel_taps) {
                out_taps[tap] += value;
            }
        }
    }
    Array2::from_shape_vec((2 * out, channels * taps), folded).expect("sizes")
}

/// Where each kernel tap of output parity `r` lands among the folded taps.
fn folded_taps(r: usize, kernel: usize) -> Vec<usize> {
    let first = upsampled_first(kernel);
    (0..kernel)
        .map(|j| (upsampled_offset(r, j, kernel) - first) as usize)
        .collect()
}

/// The gradient of `w` from that of its [`upsampled_weight`] (each tap gets the sum of where
/// it went).
pub(crate) fn upsampled_weight_gradient<T: Scalar>(
    folded: ArrayView2<'_, T>,
    out: usize,
    channels: usize,
    kernel: usize,
) -> Array3<T> {
    let taps = upsampled_taps(kernel);
    let folded = folded.as_standard_layout();
    let source = folded.as_slice().expect("standard layout");
    let mut w = vec![T::zero(); out * channels * kernel];
    for r in 0..2 {
        let landing = folded_taps(r, kernel);
        for (o, w_row) in w.chunks_exact_mut(channels * kernel).enumerate() {
            let folded_row = &source[(r * out + o) * channels * taps..][..channels * taps];
            for (kernel_taps, in_taps) in w_row
                .chunks_exact_mut(kernel)
                .zip(folded_row.chunks_exact(taps))
            {
                for (value, &tap) in kernel_taps.iter_mut().zip(&landing) {
                    *value += in_taps[tap];
                }
            }
        }
    }
    Array3::from_shape_vec((out, channels, kernel), w).expect("sizes")
}

/// The frame of `x` (relative to `t`) that tap `j` of output frame `2t + r` reads.
fn upsampled_offset(r: usize, j: usize, kernel: usize) -> isize {
    (r as isize + j as isize - (kernel / 2) as isize).div_euclid(2)
}

/// The first offset any tap reads (-2 for k = 7).
pub(crate) fn upsampled_first(kernel: usize) -> isize {
    upsampled_offset(0, 0, kernel)
}

/// The offsets the taps read, from [`upsampled_first`] (5 for k = 7).
pub(crate) fn upsampled_taps(kernel: usize) -> usize {
    (upsampled_offset(1, kernel - 1, kernel) - upsampled_first(kernel) + 1) as usize
}

/// PyTorch's weight `(out, in, k)` as the `(out, in * k)` matrix it is in memory.
pub(crate) fn weight_rows<'a, T: Scalar>(w: ArrayView3<'a, T>) -> ArrayView2<'a, T> {
    let (out, channels, kernel) = w.dim();
    w.into_shape_with_order((out, channels * kernel))
        .expect("weights are row-major")
}
