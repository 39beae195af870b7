//! A learned denoiser of capture: a window of joint positions with noise on them in, the
//! same joints cleaned out. Not in the paper, whose network is asked to "fix the corrupted
//! source motion" as a side effect of retargeting it; on this machine's hour of training that
//! network stands further from the clean motion than a low-pass filter does (ARCHITECTURE.md,
//! mocap-latent-opt, sessions 16 and 17). This one is learnt for that job alone.
//!
//! It is fully convolutional over time (no pooling, so any clip length runs whole). Its
//! answer is the noisy values plus two branches, a residual:
//! - `linear`: multi-channel FIR filters (each joint's cleaned place may draw on every
//!   joint's neighbouring frames, which a per-channel filter cannot), solved by least squares
//!   ([`Denoiser::fit_linear_branch`]): one, or a bank of one per noise level
//!   ([`DenoiserConfig::levels`]) chosen by the clip's estimated noise ([`noise_estimate`]);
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
mod training;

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
    /// for its level ([`Denoiser::fit_linear_branch`]; frozen): a window is filtered by the
    /// two nearest its estimated level ([`noise_estimate`]), blended linearly between them
    /// and clamped at the ends. Empty: one linear filter for every level, trainable.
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

    /// Whether a window's noise level is an input (the deep branch reads it, or the bank
    /// chooses by it).
    pub fn reads_noise_level(&self) -> bool {
        self.noise_input || !self.levels.is_empty()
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
        (0..noisy.shape()[0])
            .map(|w| {
                let window = noisy
                    .index_axis(Axis(0), w)
                    .into_dimensionality::<ndarray::Ix2>()
                    .expect("(frames, channels)");
                let r = real.get(w).copied().unwrap_or(window.nrows());
                noise_estimate(window.slice_axis(Axis(0), ndarray::Slice::from(..r)))
            })
            .collect()
    }

    /// `levels` as a channel of `frames` values per window, `(batch, frames, 1)`.
    pub fn level_channel(&self, levels: &[f64], frames: usize) -> ArrayD<T> {
        let mut out = ArrayD::zeros(IxDyn(&[levels.len(), frames, 1]));
        for (w, &level) in levels.iter().enumerate() {
            out.index_axis_mut(Axis(0), w).fill(T::from_f64(level));
        }
        out
    }

    /// The bank's answer for `standardized (batch, padded frames, channels)`: each window
    /// through the two filters whose levels bracket its own (`levels`, one per window),
    /// blended linearly between them (the nearest end's alone outside the bank). Frozen
    /// weights, so it is computed off any tape.
    pub fn bank_output(&self, standardized: &ArrayD<T>, levels: &[f64]) -> ArrayD<T> {
        let bank = &self.config.levels;
        assert!(
            !bank.is_empty(),
            "bank_output: this denoiser has one filter"
        );
        let mut out = ArrayD::zeros(standardized.raw_dim());
        for (w, &level) in levels.iter().enumerate() {
            let upper = bank.partition_point(|&l| l < level).min(bank.len() - 1);
            let lower = upper.saturating_sub(1);
            // `lower` is below the level wherever it differs from `upper`.
            let share = if upper == lower {
                1.0
            } else {
                ((level - bank[lower]) / (bank[upper] - bank[lower])).min(1.0)
            };
            let window = standardized
                .index_axis(Axis(0), w)
                .to_owned()
                .insert_axis(Axis(0));
            let through = |filter: usize| {
                let mut tape = Tape::new();
                let x = tape.input(window.clone(), false);
                let weight = tape.constant(&self.params.tensors()[2 * filter]);
                let bias = tape.constant(&self.params.tensors()[2 * filter + 1]);
                let y = tape.conv1d(x, weight, bias);
                tape.value(y).index_axis(Axis(0), 0).to_owned()
            };
            let blended = if share >= 1.0 {
                through(upper)
            } else {
                let (a, b) = (through(lower), through(upper));
                a.mapv(|v| v * T::from_f64(1.0 - share)) + b.mapv(|v| v * T::from_f64(share))
            };
            out.index_axis_mut(Axis(0), w).assign(&blended);
        }
        out
    }

    /// What [`Denoiser::forward`] reads for `noisy (batch, frames, channels)`, whose windows'
    /// first `real[w]` frames are motion: the values padded, standardized, the noise level
    /// channel (if the deep branch reads it) and the bank's answer (if there is a bank).
    pub fn inputs(&self, noisy: &ArrayD<T>, real: &[usize]) -> DenoiserInputs<T> {
        let padded_frames = noisy.shape()[1] + 2 * self.reach();
        let levels = self
            .config
            .reads_noise_level()
            .then(|| self.window_levels(noisy, real));
        let padded = self.pad(noisy);
        let standardized = self.standardize(&padded);
        let level = match (&levels, self.config.noise_input) {
            (Some(levels), true) => Some(self.level_channel(levels, padded_frames)),
            _ => None,
        };
        let bank = match (&levels, self.config.levels.is_empty()) {
            (Some(levels), false) => Some(self.bank_output(&standardized, levels)),
            _ => None,
        };
        let detrended = (self.config.detrend && self.config.layers > 0)
            .then(|| detrended(&standardized, self.config.linear_kernel / 2));
        DenoiserInputs {
            noisy: padded,
            standardized,
            level,
            bank,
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
        let (frames, channels) = noisy.dim();
        assert_eq!(channels, self.config.channels, "denoise: channel count");
        if frames == 0 {
            return Array2::zeros((0, channels));
        }
        let batch = noisy
            .to_owned()
            .into_shape_with_order(IxDyn(&[1, frames, channels]))
            .expect("one window");
        let inputs = self.inputs(&batch, &[frames]);
        let mut tape = Tape::new();
        let vars = self.record(&mut tape, false);
        let recorded = inputs.record(&mut tape);
        let out = self.forward(&mut tape, &vars, &recorded);
        tape.value(out)
            .to_owned()
            .into_shape_with_order((frames, channels))
            .expect("one window")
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

/// What [`Denoiser::forward`] reads, as arrays ([`Denoiser::inputs`]).
#[derive(Debug, Clone)]
pub struct DenoiserInputs<T> {
    /// The noisy values, padded ([`Denoiser::pad`]).
    pub noisy: ArrayD<T>,
    /// The same standardized.
    pub standardized: ArrayD<T>,
    /// Each window's noise level as a channel, if the deep branch reads it.
    pub level: Option<ArrayD<T>>,
    /// The bank's answer, if the linear branch is a bank.
    pub bank: Option<ArrayD<T>>,
    /// The standardized values less their local mean, if the deep branch reads them.
    pub detrended: Option<ArrayD<T>>,
}

/// [`DenoiserInputs`] on a tape.
#[derive(Debug, Clone, Copy)]
pub struct RecordedInputs {
    /// The noisy values, padded.
    pub noisy: Var,
    /// The same standardized.
    pub standardized: Var,
    /// The noise level channel.
    pub level: Option<Var>,
    /// The bank's answer.
    pub bank: Option<Var>,
    /// The detrended values.
    pub detrended: Option<Var>,
}

impl<T: Scalar> DenoiserInputs<T> {
    /// Every input on `tape`, none of them differentiated.
    pub fn record(self, tape: &mut Tape<'_, T>) -> RecordedInputs {
        RecordedInputs {
            noisy: tape.input(self.noisy, false),
            standardized: tape.input(self.standardized, false),
            level: self.level.map(|l| tape.input(l, false)),
            bank: self.bank.map(|b| tape.input(b, false)),
            detrended: self.detrended.map(|d| tape.input(d, false)),
        }
    }
}
