//! White noise read on a clip itself: its deviation (`noise_estimate`) and its covariance
//! across channels (`noise_covariance`), from fourth differences over time, where motion at
//! 60 fps has little power and white noise 70 times its variance.

use ndarray::{Array2, ArrayView2, Axis};

use crate::scalar::Scalar;

/// The white noise on `values (frames, channels)`, as a deviation per channel (cm): the
/// median absolute fourth difference over frames and channels, scaled to a deviation (a
/// Gaussian's median absolute value is 0.6745 deviations; a fourth difference of white noise
/// has 70 times its variance). Motion's own fourth difference is small at 60 fps, and the
/// median ignores the frames where it is not: on clean Bandai windows it reads 0.05 cm
/// (0.001 to 0.085), with 0.3 cm of jitter (0.173 per axis) 0.19, with 1 cm (0.577) 0.584.
/// Fewer than five frames read 0.
pub fn noise_estimate<T: Scalar>(values: ArrayView2<'_, T>) -> f64 {
    let frames = values.nrows();
    if frames < 5 {
        return 0.0;
    }
    let mut differences: Vec<f64> = (0..frames - 4)
        .flat_map(|t| {
            (0..values.ncols()).map(move |c| {
                let v = |k: usize| values[[t + k, c]].to_f64();
                (v(0) - 4.0 * v(1) + 6.0 * v(2) - 4.0 * v(3) + v(4)).abs()
            })
        })
        .collect();
    let middle = differences.len() / 2;
    let (_, median, _) = differences.select_nth_unstable_by(middle, f64::total_cmp);
    *median / 0.6745 / 70f64.sqrt()
}

/// The covariance across channels (cm²) of the white noise on `values (frames, channels)`,
/// from their fourth differences over time (whose covariance is 70 times the noise's), the
/// frames whose fourth difference is over [`NOISE_TRIM`] times the median length left out:
/// there the motion itself moves fast (a clap, a foot striking, a joint flipping in the
/// capture), and it is not noise. The noise on a clip normalized onto the reference body is
/// not the same on every channel nor independent across them: the fit that normalizes it
/// carries a joint's noise into the bones below it (on a Bandai clip with 1 cm of jitter, a
/// coordinate's deviation ranged from 0.27 to 1.32 cm and two channels' correlation reached
/// 0.995), and a scalar estimate read 0.47 cm where the mean deviation was 0.55. Fewer
/// than five frames read zero.
pub fn noise_covariance<T: Scalar>(values: ArrayView2<'_, T>) -> Array2<f64> {
    let (frames, channels) = values.dim();
    let mut covariance = Array2::<f64>::zeros((channels, channels));
    if frames < 5 {
        return covariance;
    }
    let differences = Array2::from_shape_fn((frames - 4, channels), |(t, c)| {
        let v = |k: usize| values[[t + k, c]].to_f64();
        v(0) - 4.0 * v(1) + 6.0 * v(2) - 4.0 * v(3) + v(4)
    });
    let lengths: Vec<f64> = differences
        .rows()
        .into_iter()
        .map(|row| row.dot(&row).sqrt())
        .collect();
    let limit = trim_limit(&lengths);
    let kept: Vec<usize> = (0..lengths.len())
        .filter(|&t| lengths[t] <= limit)
        .collect();
    let rows = differences.select(Axis(0), &kept);
    crate::matmul::product_into(1.0, rows.t(), rows.view(), 0.0, covariance.view_mut());
    covariance / (70.0 * kept.len().max(1) as f64)
}

/// [`NOISE_TRIM`] times the median of `sizes` (the upper one of an even count): what a frame's
/// or a stretch's size may be and still count as noise.
pub(super) fn trim_limit(sizes: &[f64]) -> f64 {
    let mut sorted = sizes.to_vec();
    let middle = sorted.len() / 2;
    let (_, median, _) = sorted.select_nth_unstable_by(middle, f64::total_cmp);
    NOISE_TRIM * *median
}

/// How many times the median length a frame's fourth difference may be and still count as
/// noise in [`noise_covariance`]. White noise's fourth differences over 63 channels have
/// lengths within 1.3 times their median almost always (a chi distribution of 63 degrees).
pub const NOISE_TRIM: f64 = 3.0;
