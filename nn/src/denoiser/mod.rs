//! A learned denoiser of capture: a window of joint positions with noise on them in, the
//! same joints cleaned out. Not in the paper, whose network is asked to "fix the corrupted
//! source motion" as a side effect of retargeting it; on this machine's hour of training that
//! network stands further from the clean motion than a low-pass filter does (docs/results.md).
//! This one is learnt for that job alone.
//!
//! It is fully convolutional over time (no pooling, so any clip length runs whole). Its
//! answer is the noisy values plus two branches, a residual:
//! - `linear`: multi-channel FIR filters (each joint's cleaned place may draw on every
//!   joint's neighbouring frames, which a per-channel filter cannot), solved by least squares
//!   ([`Denoiser::fit_linear_branch`]): one, or a bank of one per noise level
//!   ([`DenoiserConfig::levels`]) blended stretch by stretch of a clip by the least
//!   estimated error ([`BankBlend`]), so a clip's own motion and noise choose how hard it is
//!   smoothed;
//! - `deep`: convolutions with ELU between them, trained by Adam ([`DenoiserTraining`]) on
//!   what the filters leave; optional, since on clips unlike its training set it did harm.
//!
//! An untrained denoiser returns its input: the filters start at zero (or as a Gaussian
//! smoothing, [`Denoiser::starting_as_gaussian`]) and the last `deep` layer at zero.
//!
//! ```
//! use mocap_nn::{Denoiser, DenoiserConfig, Rng, mean_joint_distance};
//! use ndarray::{Array2, Axis, Slice};
//!
//! // Two joints moving together along a slow curve, in 30 windows of 60 frames.
//! let motion = |t: usize| (t as f32 * 0.05).sin() * 10.0;
//! let clean = Array2::from_shape_fn((1800, 6), |(t, c)| motion(t) * (1.0 + c as f32 * 0.1));
//! let config = DenoiserConfig {
//!     channels: 6, linear_kernel: 9, layers: 0, width: 0, kernel: 3,
//!     noise_input: false, levels: vec![0.05, 0.3, 1.0], detrend: false,
//! };
//! let std = clean.std_axis(Axis(0), 0.0).to_vec();
//! let mut denoiser = Denoiser::<f32>::new(config, vec![0.0; 6], std, 0);
//! let windows: Vec<_> = (0..30)
//!     .map(|w| (clean.slice_axis(Axis(0), Slice::from(w * 60..(w + 1) * 60)), 60))
//!     .collect();
//! denoiser.fit_linear_branch(&windows, 0.0, 1).unwrap();
//!
//! // Half a centimetre of noise on each coordinate: the denoiser takes most of it away.
//! let mut rng = Rng::new(1);
//! let test = clean.slice_axis(Axis(0), Slice::from(0..240)).to_owned();
//! let noisy = test.mapv(|v| v + 0.5 * rng.normal() as f32);
//! let cleaned = denoiser.denoise(noisy.view());
//! let (before, after) = (
//!     mean_joint_distance(noisy.view(), test.view()),
//!     mean_joint_distance(cleaned.view(), test.view()),
//! );
//! assert!(after < 0.5 * before, "{after} against {before}");
//! ```

mod file;
mod filters;
mod inputs;
mod noise;
mod spectrum;
mod training;

pub use inputs::{DenoiserInputs, RecordedInputs};
pub use noise::{NOISE_TRIM, noise_covariance, noise_estimate};
pub use spectrum::{
    NOISE_BAND_FROM_HZ, NOISE_HOLD_BANDS_HZ, SPECTRUM_SEGMENT_FRAMES, noise_lag_covariances,
};
pub use training::DenoiserTraining;

use crate::model::Parameters;
use crate::rng::Rng;
use crate::scalar::Scalar;
use crate::tape::{Tape, Var};
use filters::LinearMoments;
use ndarray::{Array2, ArrayD, ArrayView2, Axis, IxDyn};
use serde::{Deserialize, Serialize};

/// The sizes of a [`Denoiser`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DenoiserConfig {
    /// Values per frame (63: 21 joints x 3).
    pub channels: usize,
    /// Kernel of the `linear` branch, odd (17: 8 frames either side, 0.13 s at 60 fps).
    pub linear_kernel: usize,
    /// Convolutions of the `deep` branch (0: the linear branch alone).
    pub layers: usize,
    /// Channels between the `deep` branch's convolutions.
    pub width: usize,
    /// Kernel of the `deep` branch's convolutions, odd.
    pub kernel: usize,
    /// Whether the `deep` branch also reads the window's noise level ([`noise_estimate`]) as
    /// one more channel, so that it can clean hard where the capture is noisy and leave clean
    /// capture alone; the `linear` branch is one filter for every level.
    #[serde(default)]
    pub noise_input: bool,
    /// Noise levels (cm per coordinate, ascending) of a bank of linear filters, each solved
    /// for its level ([`Denoiser::fit_linear_branch`]; frozen): each stretch of a window is
    /// filtered by a blend of two neighbouring filters, or of the lowest and none, the one
    /// of least estimated error ([`BankBlend`]). Empty: one linear filter for every level,
    /// trainable.
    #[serde(default)]
    pub levels: Vec<f64>,
    /// Whether the `deep` branch reads each standardized value less its mean over the
    /// `linear_kernel` frames about it, rather than the value: what is noise is how a joint
    /// moves from frame to frame, not where it is, and a branch that saw where the joints
    /// are learnt the training set's poses (on CMU clips with 1 cm of jitter, 1.25 cm from
    /// the clean baseline after three epochs against the filters alone's 0.73).
    #[serde(default)]
    pub detrend: bool,
}

impl DenoiserConfig {
    /// Why these sizes cannot make a denoiser, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        if self.channels == 0 {
            return Err("a denoiser needs at least one channel".into());
        }
        if self.linear_kernel % 2 == 0 || self.kernel % 2 == 0 {
            return Err(format!(
                "kernels must be odd, not {} and {}",
                self.linear_kernel, self.kernel
            ));
        }
        if self.layers == 1 || (self.layers > 1 && self.width == 0) {
            return Err("the deep branch needs 0 layers, or 2 or more of some width".into());
        }
        let ascending = self.levels.windows(2).all(|pair| pair[0] < pair[1]);
        if !ascending || self.levels.iter().any(|l| !(l.is_finite() && *l >= 0.0)) {
            return Err(format!(
                "noise levels must be 0 or more cm and ascending, not {:?}",
                self.levels
            ));
        }
        Ok(())
    }

    /// The linear filters: one, or one per level of the bank.
    pub fn linear_filters(&self) -> usize {
        self.levels.len().max(1)
    }

    /// Each convolution: name, input and output channels, kernel.
    fn layers(&self) -> Vec<(String, usize, usize, usize)> {
        let mut layers: Vec<(String, usize, usize, usize)> = match self.levels.len() {
            0 => vec![(
                "linear".to_string(),
                self.channels,
                self.channels,
                self.linear_kernel,
            )],
            n => (0..n)
                .map(|i| {
                    (
                        format!("linear.{i}"),
                        self.channels,
                        self.channels,
                        self.linear_kernel,
                    )
                })
                .collect(),
        };
        for i in 0..self.layers {
            let inputs = match i {
                0 => self.channels + usize::from(self.noise_input),
                _ => self.width,
            };
            let outputs = if i + 1 == self.layers {
                self.channels
            } else {
                self.width
            };
            layers.push((format!("deep.{i}"), inputs, outputs, self.kernel));
        }
        layers
    }
}

/// The denoiser: sizes, weights, and the standardization of its input.
#[derive(Debug, Clone, PartialEq)]
pub struct Denoiser<T> {
    /// The sizes.
    pub config: DenoiserConfig,
    /// Weights (`(out, in, kernel)`, PyTorch's `Conv1d`) and biases, by layer.
    pub params: Parameters<T>,
    /// Per channel, the mean and the deviation that standardize the input.
    pub mean: Vec<f32>,
    /// See `mean`.
    pub std: Vec<f32>,
}

impl<T: Scalar> Denoiser<T> {
    /// A fresh denoiser: `linear` zero, `deep` He-normal but its last layer zero (a residual
    /// branch that starts silent, its gradient reaching the layers before once that layer
    /// has moved), zero biases, drawn from `seed`. It returns its input until trained.
    pub fn new(config: DenoiserConfig, mean: Vec<f32>, std: Vec<f32>, seed: u64) -> Denoiser<T> {
        config
            .check()
            .unwrap_or_else(|why| panic!("DenoiserConfig: {why}"));
        assert!(
            mean.len() == config.channels && std.len() == config.channels,
            "one mean and deviation per channel"
        );
        let mut rng = Rng::new(seed);
        let layers = config.layers();
        let last = layers.len() - 1;
        let (mut names, mut tensors) = (Vec::new(), Vec::new());
        for (index, (name, inputs, outputs, kernel)) in layers.into_iter().enumerate() {
            let shape = [outputs, inputs, kernel];
            let deviation = match index {
                _ if index < config.linear_filters() => 0.0,
                _ if index == last => 0.0,
                _ => (2.0 / (inputs * kernel) as f64).sqrt(),
            };
            let weight = ArrayD::from_shape_simple_fn(IxDyn(&shape), || {
                T::from_f64(deviation * rng.normal())
            });
            names.push(format!("{name}.weight"));
            tensors.push(weight);
            names.push(format!("{name}.bias"));
            tensors.push(ArrayD::zeros(IxDyn(&[outputs])));
        }
        Denoiser {
            config,
            params: Parameters::new(names, tensors),
            mean,
            std,
        }
    }

    /// Checks that `params` fits `config`, and makes the denoiser.
    pub fn from_params(
        config: DenoiserConfig,
        params: Parameters<T>,
        mean: Vec<f32>,
        std: Vec<f32>,
    ) -> Result<Denoiser<T>, String> {
        config.check()?;
        let expected: Vec<(String, Vec<usize>)> = config
            .layers()
            .into_iter()
            .flat_map(|(name, inputs, outputs, kernel)| {
                [
                    (format!("{name}.weight"), vec![outputs, inputs, kernel]),
                    (format!("{name}.bias"), vec![outputs]),
                ]
            })
            .collect();
        if expected.len() != params.names().len() {
            return Err(format!(
                "{} tensors where the denoiser has {}",
                params.names().len(),
                expected.len()
            ));
        }
        for ((name, shape), (have, tensor)) in expected
            .iter()
            .zip(params.names().iter().zip(params.tensors()))
        {
            if name != have || tensor.shape() != shape.as_slice() {
                return Err(format!(
                    "expected {name} {shape:?}, found {have} {:?}",
                    tensor.shape()
                ));
            }
        }
        if mean.len() != config.channels || std.len() != config.channels {
            return Err(format!(
                "{} means and {} deviations for {} channels",
                mean.len(),
                std.len(),
                config.channels
            ));
        }
        if std.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err("a deviation is not a positive number".into());
        }
        Ok(Denoiser {
            config,
            params,
            mean,
            std,
        })
    }

    /// The same denoiser with its `linear` branch set to Gaussian smoothing of `sigma`
    /// frames, each channel alone: an untrained denoiser is then a low-pass filter, and
    /// training starts from the filter instead of from the noisy input. (The branch reads
    /// standardized values and adds to the noisy ones, so its taps are the deviation times
    /// the Gaussian's weights, less the identity at the centre.)
    pub fn starting_as_gaussian(mut self, sigma: f64) -> Denoiser<T> {
        let kernel = self.config.linear_kernel;
        let half = (kernel / 2) as f64;
        let taps: Vec<f64> = (0..kernel)
            .map(|k| (-0.5 * ((k as f64 - half) / sigma).powi(2)).exp())
            .collect();
        let total: f64 = taps.iter().sum();
        let std = self.std.clone();
        for filter in 0..self.config.linear_filters() {
            let weight = &mut self.params.tensors_mut()[2 * filter];
            weight.fill(T::zero());
            for (c, &deviation) in std.iter().enumerate() {
                for (k, tap) in taps.iter().enumerate() {
                    let identity = if k == kernel / 2 { 1.0 } else { 0.0 };
                    weight[[c, c, k]] =
                        T::from_f64(f64::from(deviation) * (tap / total - identity));
                }
            }
        }
        self
    }

    /// Sets the `linear` branch to the least-squares answer on `clean` windows (each
    /// `(frames, channels)`, its first `real` frames motion) under white noise of
    /// `noise_variance` (per channel, the mean over the noise levels trained on), the `deep`
    /// branch left out: the multi-channel Wiener filter of its kernel. The noise's share is
    /// its expectation (independent of the motion, of other channels and frames), so no
    /// noise is drawn. Every `frame_step`-th frame at least a kernel's half from either end
    /// is a sample. Training with Adam then starts from the best linear filter instead of
    /// finding it, which it does slowly: each weight's step is the learning rate whatever
    /// its gradient, and the filter's taps are many. With a bank of levels
    /// ([`DenoiserConfig::levels`]) each filter of the bank is solved at its own level and
    /// `noise_variance` is not used.
    pub fn fit_linear_branch(
        &mut self,
        clean: &[(ArrayView2<'_, f32>, usize)],
        noise_variance: f64,
        frame_step: usize,
    ) -> Result<(), String> {
        let moments = LinearMoments::of(self, clean, frame_step)?;
        let variances: Vec<f64> = if self.config.levels.is_empty() {
            vec![noise_variance]
        } else {
            self.config.levels.iter().map(|l| l * l).collect()
        };
        for (index, variance) in variances.into_iter().enumerate() {
            let (w, b) = moments.filter(self, variance)?;
            let tensors = self.params.tensors_mut();
            tensors[2 * index] = w;
            tensors[2 * index + 1] = b;
        }
        Ok(())
    }

    /// `noisy (batch, frames, channels)` standardized by the denoiser's statistics.
    pub fn standardize(&self, noisy: &ArrayD<T>) -> ArrayD<T> {
        let mut out = noisy.clone();
        for mut frame in out.lanes_mut(Axis(noisy.ndim() - 1)) {
            for ((v, &m), &s) in frame.iter_mut().zip(&self.mean).zip(&self.std) {
                *v = (*v - T::from_f64(f64::from(m))) / T::from_f64(f64::from(s));
            }
        }
        out
    }

    /// Records the parameters on `tape` (trainable or frozen), in [`Parameters`] order.
    pub fn record<'p>(&'p self, tape: &mut Tape<'p, T>, trainable: bool) -> Vec<Var> {
        self.params.record(tape, trainable)
    }

    /// Frames a value's edge reaches inwards through the network: the longer of the two
    /// branches' half-widths.
    pub fn reach(&self) -> usize {
        let c = &self.config;
        (c.linear_kernel / 2).max(c.layers * (c.kernel / 2))
    }

    /// `x (batch, frames, channels)` with [`Denoiser::reach`] frames more at either end,
    /// copies of the first and last: the convolutions pad with zeros, which after
    /// standardizing is the mean pose, far from a clip's first and last frames.
    pub fn pad(&self, x: &ArrayD<T>) -> ArrayD<T> {
        let reach = self.reach();
        let frames = x.shape()[1];
        assert!(frames > 0, "pad: no frames");
        let mut shape = x.shape().to_vec();
        shape[1] += 2 * reach;
        let mut out = ArrayD::zeros(IxDyn(&shape));
        for t in 0..shape[1] {
            let from = t.saturating_sub(reach).min(frames - 1);
            out.index_axis_mut(Axis(1), t)
                .assign(&x.index_axis(Axis(1), from));
        }
        out
    }

    /// Each window's noise level ([`noise_estimate`] over its first `real[w]` frames) of
    /// `noisy (batch, frames, channels)`.
    pub fn window_levels(&self, noisy: &ArrayD<T>, real: &[usize]) -> Vec<f64> {
        per_window(noisy, real, noise_estimate)
    }

    /// Each window's noise covariances at the lags its filters reach
    /// ([`noise_lag_covariances`]) over its first `real[w]` frames, of `noisy (batch, frames,
    /// channels)`.
    pub fn window_noise_covariances(
        &self,
        noisy: &ArrayD<T>,
        real: &[usize],
    ) -> Vec<Vec<Array2<f64>>> {
        let reach = self.config.linear_kernel / 2;
        per_window(noisy, real, |values| noise_lag_covariances(values, reach))
    }

    /// `levels` as a channel of `frames` values per window, `(batch, frames, 1)`.
    pub fn level_channel(&self, levels: &[f64], frames: usize) -> ArrayD<T> {
        let mut out = ArrayD::zeros(IxDyn(&[levels.len(), frames, 1]));
        for (w, &level) in levels.iter().enumerate() {
            out.index_axis_mut(Axis(0), w).fill(T::from_f64(level));
        }
        out
    }

    /// The bank's answer for `standardized (batch, padded frames, channels)`, its filters
    /// blended over time from the covariances of the noise on each window at the lags its
    /// filters reach ([`noise_lag_covariances`], one list per window) and its first `real[w]`
    /// frames (frozen weights, so it is computed off any tape), and each window's blends: one
    /// [`BankBlend`] per stretch of [`SURE_SEGMENT_FRAMES`] frames (overlapping by half, the
    /// last ending at the window's last real frame), with the frame it is centred on. Between two centres each filter's
    /// share is interpolated linearly, before the first and after the last it is held: a
    /// clip that stands still and then runs gets a strong filter where it stands and a weak
    /// one where it runs.
    pub fn bank_blends(
        &self,
        standardized: &ArrayD<T>,
        covariances: &[Vec<Array2<f64>>],
        real: &[usize],
    ) -> (ArrayD<T>, Vec<Vec<(usize, BankBlend)>>) {
        let filters = self.config.levels.len();
        assert!(filters > 0, "bank_blends: this denoiser has one filter");
        let (batch, padded, channels) = (
            standardized.shape()[0],
            standardized.shape()[1],
            standardized.shape()[2],
        );
        let reach = self.reach();
        let frames = padded - 2 * reach;
        let answers = self.every_filter(standardized);
        let mut out = ArrayD::zeros(standardized.raw_dim());
        let mut all_blends = Vec::with_capacity(batch);
        for w in 0..batch {
            let real = real.get(w).copied().unwrap_or(frames).min(frames);
            let window = answers.index_axis(Axis(0), w);
            // Each frame's inner products of the filters' answers, summed from the start.
            let mut running = vec![Array2::<f64>::zeros((filters, filters))];
            for t in 0..real {
                let row = window.index_axis(Axis(0), reach + t);
                let values: Vec<f64> = row.iter().map(|&v| v.to_f64()).collect();
                let mut next = running[t].clone();
                for a in 0..filters {
                    let x = &values[a * channels..(a + 1) * channels];
                    for b in a..filters {
                        let y = &values[b * channels..(b + 1) * channels];
                        let sum: f64 = x.iter().zip(y).map(|(u, v)| u * v).sum();
                        next[[a, b]] += sum;
                        if a != b {
                            next[[b, a]] += sum;
                        }
                    }
                }
                running.push(next);
            }
            let parts: Vec<PenaltyParts> = (0..filters)
                .map(|f| self.noise_penalty_parts(f, &covariances[w]))
                .collect();
            let blends: Vec<(usize, BankBlend)> = sure_segments(real)
                .into_iter()
                .map(|(from, to)| {
                    let products = &running[to] - &running[from];
                    let penalties: Vec<f64> =
                        parts.iter().map(|p| p.over(from..to, frames)).collect();
                    let blend = BankBlend::choose(&self.config.levels, products.view(), &penalties);
                    ((from + to) / 2, blend)
                })
                .collect();
            let mut target = out.index_axis_mut(Axis(0), w);
            for t in 0..frames {
                let shares = interpolated_shares(&blends, t.min(real.saturating_sub(1)), filters);
                let mut row = target.index_axis_mut(Axis(0), reach + t);
                let answer = window.index_axis(Axis(0), reach + t);
                for (f, &share) in shares.iter().enumerate() {
                    if share == 0.0 {
                        continue;
                    }
                    let share = T::from_f64(share);
                    let part = answer.slice_axis(
                        Axis(0),
                        ndarray::Slice::from(f * channels..(f + 1) * channels),
                    );
                    row.zip_mut_with(&part, |o, &v| *o += share * v);
                }
            }
            all_blends.push(blends);
        }
        (out, all_blends)
    }

    /// Every filter of the bank on `standardized (batch, padded frames, channels)` at once:
    /// one convolution of filters x channels outputs, filter `f`'s answer in channels
    /// `f * channels ..`.
    fn every_filter(&self, standardized: &ArrayD<T>) -> ArrayD<T> {
        let filters = self.config.levels.len();
        let channels = self.config.channels;
        let kernel = self.config.linear_kernel;
        let mut stacked = ArrayD::zeros(IxDyn(&[filters * channels, channels, kernel]));
        let mut biases = ArrayD::zeros(IxDyn(&[filters * channels]));
        for f in 0..filters {
            let rows = ndarray::Slice::from(f * channels..(f + 1) * channels);
            stacked
                .slice_axis_mut(Axis(0), rows)
                .assign(&self.params.tensors()[2 * f]);
            biases
                .slice_axis_mut(Axis(0), rows)
                .assign(&self.params.tensors()[2 * f + 1]);
        }
        let mut tape = Tape::new();
        let x = tape.input(standardized.clone(), false);
        let weight = tape.constant(&stacked);
        let bias = tape.constant(&biases);
        let y = tape.conv1d(x, weight, bias);
        tape.value(y).to_owned()
    }

    /// How much filter `filter`'s answer (what it adds to the noisy values) over the frames
    /// `stretch` of a window of `frames` moves with the noise on the frames it reads, of
    /// covariance `lags[l]` across channels at lag `l` (cm², `lags[l][a][b]` = E[n_a(t + l)
    /// n_b(t)], zero beyond the last; one entry for white noise): the trace of the noise's
    /// covariance with the values times the answer's derivative by them, summed over the
    /// stretch's frames (for white noise of variance s² on every channel, s² times the
    /// divergence). [`BankBlend::choose`] needs it. A frame's answer reads the frames its
    /// taps reach, and at a window's first or last frames the copies of its first or last
    /// frame in the padding ([`Denoiser::pad`]).
    pub fn noise_penalty(
        &self,
        filter: usize,
        lags: &[Array2<f64>],
        stretch: std::ops::Range<usize>,
        frames: usize,
    ) -> f64 {
        self.noise_penalty_parts(filter, lags).over(stretch, frames)
    }

    /// [`Denoiser::noise_penalty`]'s sums over the channels for filter `filter`, which do not
    /// depend on the stretch: for each tap, how its answer moves with the noise at each lag
    /// within the kernel.
    fn noise_penalty_parts(&self, filter: usize, lags: &[Array2<f64>]) -> PenaltyParts {
        let weight = &self.params.tensors()[2 * filter];
        let channels = self.config.channels;
        let kernel = self.config.linear_kernel;
        let half = kernel / 2;
        // Each entry is a sum over (answer channel c, read channel from) of a tap's weight, in
        // the standardized units it reads, times the noise's covariance at the tap's lag: an
        // inner product of two contiguous rows, laid out once (strided, through ndarray's
        // indexing, it had been 44 % of `train-denoiser`'s time).
        let taps: Vec<Vec<f64>> = (0..kernel)
            .map(|k| {
                let mut row = Vec::with_capacity(channels * channels);
                for c in 0..channels {
                    for from in 0..channels {
                        row.push(weight[[c, from, k]].to_f64() / f64::from(self.std[from]));
                    }
                }
                row
            })
            .collect();
        let mut table = vec![vec![0.0; kernel]; kernel];
        for j in 0..kernel {
            // The tap reads a value `lag` frames from the answer's frame.
            let lag = j as isize - half as isize;
            let Some(covariance) = lags.get(lag.unsigned_abs()) else {
                continue;
            };
            if lag != 0 && covariance.iter().all(|&v| v == 0.0) {
                continue;
            }
            // E[n_from(t + lag) n_c(t)] at (c, from).
            let together: Vec<f64> = (0..channels)
                .flat_map(|c| {
                    (0..channels).map(move |from| {
                        if lag >= 0 {
                            covariance[[from, c]]
                        } else {
                            covariance[[c, from]]
                        }
                    })
                })
                .collect();
            for (row, tap) in table.iter_mut().zip(&taps) {
                row[j] = crate::matmul::dot(tap, &together);
            }
        }
        PenaltyParts { table }
    }

    /// What [`Denoiser::forward`] reads for `noisy (batch, frames, channels)`, whose windows'
    /// first `real[w]` frames are motion: the values padded, standardized, the noise level
    /// channel (if the deep branch reads it) and the bank's answer (if there is a bank).
    pub fn inputs(&self, noisy: &ArrayD<T>, real: &[usize]) -> DenoiserInputs<T> {
        let padded_frames = noisy.shape()[1] + 2 * self.reach();
        let levels = self
            .config
            .noise_input
            .then(|| self.window_levels(noisy, real));
        let padded = self.pad(noisy);
        let standardized = self.standardize(&padded);
        let level = match (&levels, self.config.noise_input) {
            (Some(levels), true) => Some(self.level_channel(levels, padded_frames)),
            _ => None,
        };
        let (bank, blends, noise_lags) = if self.config.levels.is_empty() {
            (None, Vec::new(), Vec::new())
        } else {
            let covariances = self.window_noise_covariances(noisy, real);
            let (bank, blends) = self.bank_blends(&standardized, &covariances, real);
            (Some(bank), blends, covariances)
        };
        let detrended = (self.config.detrend && self.config.layers > 0)
            .then(|| detrended(&standardized, self.config.linear_kernel / 2));
        DenoiserInputs {
            noisy: padded,
            standardized,
            level,
            bank,
            blends,
            noise_lags,
            detrended,
        }
    }

    /// The cleaned values, `(batch, frames, channels)`: the noisy values plus both branches
    /// of the standardized ones (the linear branch's the bank's answer where there is a
    /// bank), all of [`Denoiser::inputs`] recorded on `tape` ([`DenoiserInputs::record`]),
    /// the answer cropped back to the frames before padding.
    pub fn forward(&self, tape: &mut Tape<'_, T>, vars: &[Var], inputs: &RecordedInputs) -> Var {
        let reach = self.reach();
        let shape = tape.value(inputs.noisy).shape().to_vec();
        let frames = shape[1] - 2 * reach;
        let standardized = inputs.standardized;
        let mut out = match inputs.bank {
            Some(bank) => bank,
            None => tape.conv1d(standardized, vars[0], vars[1]),
        };
        if self.config.layers > 0 {
            let first = 2 * self.config.linear_filters();
            let deep_input = inputs.detrended.unwrap_or(standardized);
            let mut h = match (self.config.noise_input, inputs.level) {
                (false, _) => deep_input,
                (true, Some(level)) => {
                    // Channels side by side: as (batch x frames) rows, then back.
                    let rows = shape[0] * shape[1];
                    let a = tape.reshape(deep_input, &[rows, shape[2]]);
                    let b = tape.reshape(level, &[rows, 1]);
                    let joined = tape.concat(a, b);
                    tape.reshape(joined, &[shape[0], shape[1], shape[2] + 1])
                }
                (true, None) => panic!("this denoiser reads the noise level: pass it"),
            };
            for layer in 0..self.config.layers {
                if layer > 0 {
                    h = tape.elu(h);
                }
                h = tape.conv1d(h, vars[first + 2 * layer], vars[first + 1 + 2 * layer]);
            }
            out = tape.add(out, h);
        }
        let sum = tape.add(inputs.noisy, out);
        tape.frames(sum, reach, frames)
    }

    /// One clip's values `(frames, channels)` cleaned, whole (no windows: the network has no
    /// pooling, so any length runs).
    pub fn denoise(&self, noisy: ArrayView2<'_, T>) -> Array2<T> {
        self.denoise_explained(noisy).cleaned
    }

    /// [`Denoiser::denoise`], how its bank blended its filters over the clip and the noise it
    /// read there ([`Denoised`]).
    pub fn denoise_explained(&self, noisy: ArrayView2<'_, T>) -> Denoised<T> {
        let (frames, channels) = noisy.dim();
        assert_eq!(channels, self.config.channels, "denoise: channel count");
        let reach = self.config.linear_kernel / 2;
        if frames == 0 {
            return Denoised {
                cleaned: Array2::zeros((0, channels)),
                blends: Vec::new(),
                noise_lags: vec![Array2::zeros((channels, channels)); reach + 1],
            };
        }
        let batch = noisy
            .to_owned()
            .into_shape_with_order(IxDyn(&[1, frames, channels]))
            .expect("one window");
        let mut inputs = self.inputs(&batch, &[frames]);
        let blends = inputs.blends.pop().unwrap_or_default();
        // The bank's own reading; a denoiser without a bank reads none, so it is read here.
        let noise_lags = inputs
            .noise_lags
            .pop()
            .unwrap_or_else(|| noise_lag_covariances(noisy, reach));
        let mut tape = Tape::new();
        let vars = self.record(&mut tape, false);
        let recorded = inputs.record(&mut tape);
        let out = self.forward(&mut tape, &vars, &recorded);
        let cleaned = tape
            .value(out)
            .to_owned()
            .into_shape_with_order((frames, channels))
            .expect("one window");
        Denoised {
            cleaned,
            blends,
            noise_lags,
        }
    }

    /// The same denoiser in another scalar type (f64 to check gradients, f32 to run).
    pub fn cast<U: Scalar>(&self) -> Denoiser<U> {
        Denoiser {
            config: self.config.clone(),
            params: self.params.cast(),
            mean: self.mean.clone(),
            std: self.std.clone(),
        }
    }
}

/// `measure` of each window of `noisy (batch, frames, channels)`, over its first `real[w]`
/// frames (all of them where `real` has no entry).
fn per_window<T: Scalar, R>(
    noisy: &ArrayD<T>,
    real: &[usize],
    measure: impl Fn(ArrayView2<'_, T>) -> R,
) -> Vec<R> {
    (0..noisy.shape()[0])
        .map(|w| {
            let window = noisy
                .index_axis(Axis(0), w)
                .into_dimensionality::<ndarray::Ix2>()
                .expect("(frames, channels)");
            let r = real.get(w).copied().unwrap_or(window.nrows());
            measure(window.slice_axis(Axis(0), ndarray::Slice::from(..r)))
        })
        .collect()
}

/// `x (batch, frames, channels)` less each value's mean over the `half` frames either side
/// of it (fewer at the ends).
fn detrended<T: Scalar>(x: &ArrayD<T>, half: usize) -> ArrayD<T> {
    let mut out = x.clone();
    let frames = x.shape()[1];
    for (w, mut window) in out.axis_iter_mut(Axis(0)).enumerate() {
        let source = x.index_axis(Axis(0), w);
        for t in 0..frames {
            let (from, to) = (t.saturating_sub(half), (t + half + 1).min(frames));
            let count = T::from_f64((to - from) as f64);
            let sum = source
                .slice_axis(Axis(0), ndarray::Slice::from(from..to))
                .sum_axis(Axis(0));
            let mut row = window.index_axis_mut(Axis(0), t);
            row.zip_mut_with(&sum, |v, &s| *v -= s / count);
        }
    }
    out
}

/// A filter's noise penalty ([`Denoiser::noise_penalty`]) by tap and lag: `table[k][j]` is
/// how tap `k`'s share of a frame's answer moves with the noise on the value `j - half`
/// frames from that frame.
#[derive(Debug, Clone, Default)]
struct PenaltyParts {
    table: Vec<Vec<f64>>,
}

impl PenaltyParts {
    /// The penalty at frame `t` of a window of `frames`: tap `k` reads frame `t + k - half`,
    /// held at the window's first and last frame (the padding's copies).
    fn at(&self, t: usize, frames: usize) -> f64 {
        let half = self.table.len() / 2;
        self.table
            .iter()
            .enumerate()
            .map(|(k, row)| {
                let read = (t + k).saturating_sub(half).min(frames - 1);
                row[read + half - t]
            })
            .sum()
    }

    /// The penalty over the frames `stretch` of a window of `frames`.
    fn over(&self, stretch: std::ops::Range<usize>, frames: usize) -> f64 {
        if stretch.is_empty() {
            return 0.0;
        }
        let half = self.table.len() / 2;
        let inner = half..frames.saturating_sub(half).max(half);
        let interior: f64 = (0..self.table.len()).map(|k| self.table[k][k]).sum();
        let inside = stretch.start.max(inner.start)..stretch.end.min(inner.end);
        let mut total = inside.len() as f64 * interior;
        for t in stretch {
            if !inside.contains(&t) {
                total += self.at(t, frames);
            }
        }
        total
    }
}

/// Frames over which [`BankBlend::choose`] weighs a bank's filters (2 s at 60 fps): long
/// enough that the risk estimate is steady (7,560 values of 63 channels), short enough to
/// follow a clip from standing to running.
pub const SURE_SEGMENT_FRAMES: usize = 120;

/// The stretches `(from, to)` of `real` frames that [`Denoiser::bank_blends`] chooses on:
/// [`SURE_SEGMENT_FRAMES`] long, starting every half of that, the last ending at `real`
/// (one stretch of every frame when the window is shorter).
fn sure_segments(real: usize) -> Vec<(usize, usize)> {
    let length = SURE_SEGMENT_FRAMES;
    if real <= length {
        return vec![(0, real)];
    }
    let hop = length / 2;
    let mut segments: Vec<(usize, usize)> = (0..)
        .map(|i| i * hop)
        .take_while(|&from| from + length <= real)
        .map(|from| (from, from + length))
        .collect();
    if segments.last().is_some_and(|&(_, to)| to < real) {
        segments.push((real - length, real));
    }
    segments
}

/// Each filter's share at frame `t`, between the blends (each at its centre frame) that
/// bracket it, linearly; held before the first centre and after the last.
fn interpolated_shares(blends: &[(usize, BankBlend)], t: usize, filters: usize) -> Vec<f64> {
    let shares_of = |blend: &BankBlend| {
        let mut shares = vec![0.0; filters];
        if let Some(lower) = blend.lower {
            shares[lower] += 1.0 - blend.share;
        }
        shares[blend.upper] += blend.share;
        shares
    };
    let after = blends.partition_point(|&(centre, _)| centre <= t);
    match (after.checked_sub(1), blends.get(after)) {
        (Some(before), Some(&(next_centre, ref next))) => {
            let (centre, ref blend) = blends[before];
            let a = (t - centre) as f64 / (next_centre - centre) as f64;
            shares_of(blend)
                .into_iter()
                .zip(shares_of(next))
                .map(|(x, y)| (1.0 - a) * x + a * y)
                .collect()
        }
        (Some(before), None) => shares_of(&blends[before].1),
        (None, Some((_, next))) => shares_of(next),
        (None, None) => vec![0.0; filters],
    }
}

/// How a stretch of a window is cleaned by a bank of filters: a blend of two neighbouring
/// filters, or of the lowest filter and nothing at all, chosen for that stretch by Stein's
/// unbiased risk estimate (SURE; Stein 1981, the rule of Donoho and Johnstone's SureShrink,
/// 1995).
///
/// Under Gaussian noise of a known covariance (across channels and over
/// time: [`noise_lag_covariances`]), the squared error of a denoiser f at the noisy values x
/// is estimated without the clean values by |f(x) - x|^2 + 2 tr(covariance x df/dx) -
/// tr(covariance), in expectation exactly. A filter's answer is linear in x, so each
/// blend's estimate is a quadratic in its share, minimized in closed form; the blend with
/// the least estimate is the stretch's. Choosing by the noise level alone ([`noise_estimate`]), the filter solved for
/// that level, suits motion like the training set's; elsewhere it blurred, since a filter leans on its prior, Bandai's slow actions.
/// With 1 cm of jitter, by `eval` (cm from the clean baseline, first body): the held-out
/// runs 0.768 by the level, 0.665 by SURE (the 6 Hz filter 0.871); CMU 0.726 and 0.551 (the
/// filter 0.644); Bandai validation 0.586 and 0.584.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BankBlend {
    /// The lower filter of the blend, `None` for nothing (the noisy values as they are).
    pub lower: Option<usize>,
    /// The upper filter of the blend.
    pub upper: usize,
    /// The upper filter's share, from 0 to 1; the lower's is the rest.
    pub share: f64,
    /// The noise level the blend stands for (cm per coordinate): the filters' levels
    /// interpolated by the share, nothing at 0.
    pub level: f64,
    /// Its risk estimate less the noise's total over the stretch (the same for every blend):
    /// |f(x) - x|^2 + 2 x its penalty ([`Denoiser::noise_penalty`], blended), cm².
    pub risk: f64,
}

impl BankBlend {
    /// The blend of least estimated risk, from the filters' answers' inner products over
    /// the stretch (`products[a][b]`, each answer being what the filter adds to the noisy
    /// values) and their noise penalties (`penalties[f]`: the sum over the stretch's values
    /// of the noise's covariance times the answer's derivative by the values, which for
    /// white noise of variance s² is s² div).
    pub fn choose(
        levels: &[f64],
        products: ndarray::ArrayView2<'_, f64>,
        penalties: &[f64],
    ) -> BankBlend {
        let pairs = std::iter::once((None, 0)).chain((1..levels.len()).map(|u| (Some(u - 1), u)));
        pairs
            .map(|(lower, upper)| {
                let (p, q, d_lower) = match lower {
                    Some(l) => (products[[l, l]], products[[l, upper]], penalties[l]),
                    None => (0.0, 0.0, 0.0),
                };
                let (r, d_upper) = (products[[upper, upper]], penalties[upper]);
                let risk = |a: f64| {
                    (1.0 - a).powi(2) * p
                        + 2.0 * a * (1.0 - a) * q
                        + a * a * r
                        + 2.0 * ((1.0 - a) * d_lower + a * d_upper)
                };
                let curvature = p - 2.0 * q + r;
                let share = if curvature > 0.0 {
                    ((p - q - (d_upper - d_lower)) / curvature).clamp(0.0, 1.0)
                } else {
                    // A straight line: its better end.
                    if risk(1.0) < risk(0.0) { 1.0 } else { 0.0 }
                };
                let from = lower.map_or(0.0, |l| levels[l]);
                BankBlend {
                    lower,
                    upper,
                    share,
                    level: from + share * (levels[upper] - from),
                    risk: risk(share),
                }
            })
            .min_by(|a, b| a.risk.total_cmp(&b.risk))
            .expect("a bank has a filter")
    }
}

/// The mean distance (cm) between the joints of `a` and `b (frames, joints x 3)`.
pub fn mean_joint_distance(a: ArrayView2<'_, f32>, b: ArrayView2<'_, f32>) -> f64 {
    assert_eq!(a.dim(), b.dim(), "mean_joint_distance: shapes differ");
    let (frames, channels) = a.dim();
    let joints = channels / 3;
    let mut total = 0.0;
    for t in 0..frames {
        for j in 0..joints {
            let d2: f64 = (0..3)
                .map(|k| f64::from(a[[t, 3 * j + k]] - b[[t, 3 * j + k]]).powi(2))
                .sum();
            total += d2.sqrt();
        }
    }
    total / (frames * joints).max(1) as f64
}

/// One clip cleaned ([`Denoiser::denoise_explained`]), and what the cleaning read.
#[derive(Debug, Clone)]
pub struct Denoised<T> {
    /// The cleaned values, `(frames, channels)`.
    pub cleaned: Array2<T>,
    /// How the bank blended its filters over the clip: each stretch's [`BankBlend`] with the
    /// frame it is centred on; empty without a bank.
    pub blends: Vec<(usize, BankBlend)>,
    /// The noise's covariances across channels at lags 0 to the filters' reach
    /// ([`noise_lag_covariances`]): the bank's reading, read for it alone where there is no
    /// bank.
    pub noise_lags: Vec<Array2<f64>>,
}
