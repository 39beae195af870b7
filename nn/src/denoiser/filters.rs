//! The denoiser's linear filters, solved by least squares: the clean taps' second moments
//! and each noise level's filter from them.

use super::Denoiser;
use crate::scalar::Scalar;
use ndarray::{Array2, ArrayD, ArrayView2, Axis, IxDyn};

/// What the filters are solved from: the second moments of the standardized clean taps'
/// differences over the samples of [`Denoiser::fit_linear_branch`]. The noise is added when
/// a filter is solved, so one pass over the windows gives the filter of every noise level.
pub(super) struct LinearMoments {
    /// The covariance of the taps' differences from the centre tap (standardized, clean).
    differences: Array2<f64>,
}

/// The tap of difference `j` of a kernel whose centre is `half`: the centre left out.
fn tap(half: usize, j: usize) -> usize {
    if j < half { j } else { j + 1 }
}

impl LinearMoments {
    pub(super) fn of<T: Scalar>(
        model: &Denoiser<T>,
        clean: &[(ArrayView2<'_, f32>, usize)],
        frame_step: usize,
    ) -> Result<LinearMoments, String> {
        let channels = model.config.channels;
        let kernel = model.config.linear_kernel;
        let half = kernel / 2;
        let inputs = channels * kernel;
        let std: Vec<f64> = model.std.iter().map(|&s| f64::from(s)).collect();
        let mean: Vec<f64> = model.mean.iter().map(|&m| f64::from(m)).collect();
        // Rows of the design (standardized taps, index c' * kernel + k), a block at a time
        // into the sums.
        const BLOCK: usize = 2048;
        let mut uu = Array2::<f64>::zeros((inputs, inputs));
        let mut count = 0usize;
        let mut design = Array2::<f64>::zeros((BLOCK, inputs));
        let mut filled = 0;
        let flush = |design: &Array2<f64>, rows: usize, uu: &mut Array2<f64>| {
            let d = design.slice_axis(Axis(0), ndarray::Slice::from(..rows));
            crate::matmul::product_into(1.0, d.t(), d, 1.0, uu.view_mut());
        };
        for &(window, real) in clean {
            if window.ncols() != channels {
                return Err(format!(
                    "a window of {} channels, not {channels}",
                    window.ncols()
                ));
            }
            let real = real.min(window.nrows());
            if real < kernel {
                continue;
            }
            for t in (half..real - half).step_by(frame_step.max(1)) {
                let mut row = design.row_mut(filled);
                for c in 0..channels {
                    for k in 0..kernel {
                        row[c * kernel + k] =
                            (f64::from(window[[t + k - half, c]]) - mean[c]) / std[c];
                    }
                }
                filled += 1;
                count += 1;
                if filled == BLOCK {
                    flush(&design, filled, &mut uu);
                    filled = 0;
                }
            }
        }
        flush(&design, filled, &mut uu);
        let unknowns = channels * (kernel - 1);
        if count <= unknowns {
            return Err(format!(
                "{count} samples for a filter of {unknowns} taps: more windows are needed"
            ));
        }
        // Second moments per sample (the regression has no intercept: differences of a
        // stationary motion have none).
        uu.mapv_inplace(|v| v / count as f64);
        // Their differences from the centre tap, channel by channel, as the filters read
        // them: feature f is channel f / taps at tap `tap(f % taps)`.
        let taps = kernel - 1;
        let at = |c: usize, k: usize| c * kernel + k;
        let differences = Array2::from_shape_fn((unknowns, unknowns), |(f, g)| {
            let (c1, k1) = (f / taps, tap(half, f % taps));
            let (c2, k2) = (g / taps, tap(half, g % taps));
            uu[[at(c1, k1), at(c2, k2)]]
                - uu[[at(c1, k1), at(c2, half)]]
                - uu[[at(c1, half), at(c2, k2)]]
                + uu[[at(c1, half), at(c2, half)]]
        });
        Ok(LinearMoments { differences })
    }

    /// The linear branch's weight and bias for white noise of `variance` per channel (cm²).
    ///
    /// The filter estimates the noise on each frame from differences alone: the taps
    /// relative to the centre frame, `u(t + k) - u(t)`, channel by channel. A constant
    /// pose, whatever it is, then passes unchanged. Regressing the clean values on the taps
    /// themselves (a first fit) shrank every pose towards the training set's mean
    /// pose, as a Wiener filter does towards its prior's mean: on CMU clips with 1 cm of
    /// jitter the baseline on the denoised source stood 1.80 cm from the clean one with the
    /// bank alone, against the noisy baseline's 1.27; with differences, 0.73. With differences, the noise's share of their covariance
    /// is the variance (standardized) times 1 + [same tap], and their covariance with the
    /// noise at the centre, the value to remove, the variance over the deviation on the
    /// channel's own taps.
    pub(super) fn filter<T: Scalar>(
        &self,
        model: &Denoiser<T>,
        variance: f64,
    ) -> Result<(ArrayD<T>, ArrayD<T>), String> {
        let channels = model.config.channels;
        let kernel = model.config.linear_kernel;
        let half = kernel / 2;
        let taps = kernel - 1;
        let features = channels * taps;
        let std: Vec<f64> = model.std.iter().map(|&s| f64::from(s)).collect();
        let mut dd = self.differences.clone();
        for f in 0..features {
            let (c1, k1) = (f / taps, tap(half, f % taps));
            for g in (c1 * taps)..(c1 + 1) * taps {
                let k2 = tap(half, g % taps);
                let noise = variance / (std[c1] * std[c1]);
                dd[[f, g]] += noise * if k1 == k2 { 2.0 } else { 1.0 };
            }
        }
        // A ridge of a millionth of the mean variance keeps the solve well posed where the
        // noise is nil and channels move together exactly (a joint fixed to another).
        let ridge = 1e-6 * (0..features).map(|f| dd[[f, f]]).sum::<f64>() / features as f64;
        for f in 0..features {
            dd[[f, f]] += ridge;
        }
        // The value to estimate is minus the noise at the centre, in cm.
        let mut dr = Array2::<f64>::zeros((features, channels));
        for f in 0..features {
            let c1 = f / taps;
            dr[[f, c1]] = variance / std[c1];
        }
        let weights = solve_symmetric(dd, dr)?;
        let mut w = ArrayD::zeros(IxDyn(&[channels, channels, kernel]));
        for out in 0..channels {
            for f in 0..features {
                let (from, k) = (f / taps, tap(half, f % taps));
                let a = weights[[f, out]];
                w[[out, from, k]] = T::from_f64(a);
                w[[out, from, half]] -= T::from_f64(a);
            }
        }
        Ok((w, ArrayD::zeros(IxDyn(&[channels]))))
    }
}

/// `a x = b` for a symmetric positive definite `a` (Cholesky, in place), every column of `b`.
fn solve_symmetric(mut a: Array2<f64>, mut b: Array2<f64>) -> Result<Array2<f64>, String> {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[[j, j]];
        for k in 0..j {
            d -= a[[j, k]] * a[[j, k]];
        }
        if d.is_nan() || d <= 0.0 {
            return Err(format!("the normal equations are singular at tap {j}"));
        }
        let d = d.sqrt();
        a[[j, j]] = d;
        for i in j + 1..n {
            let mut v = a[[i, j]];
            for k in 0..j {
                v -= a[[i, k]] * a[[j, k]];
            }
            a[[i, j]] = v / d;
        }
    }
    for c in 0..b.ncols() {
        for i in 0..n {
            let mut v = b[[i, c]];
            for k in 0..i {
                v -= a[[i, k]] * b[[k, c]];
            }
            b[[i, c]] = v / a[[i, i]];
        }
        for i in (0..n).rev() {
            let mut v = b[[i, c]];
            for k in i + 1..n {
                v -= a[[k, i]] * b[[k, c]];
            }
            b[[i, c]] = v / a[[i, i]];
        }
    }
    Ok(b)
}
