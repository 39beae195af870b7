//! A learned denoiser of capture: a window of joint positions with noise on them in, the
//! same joints cleaned out. Not in the paper, whose network is asked to "fix the corrupted
//! source motion" as a side effect of retargeting it; on this machine's hour of training that
//! network stands further from the clean motion than a low-pass filter does (ARCHITECTURE.md,
//! mocap-latent-opt, sessions 16 and 17). This one is trained for that job alone.
//!
//! The network is fully convolutional over time (no pooling, so any clip length runs whole):
//! the noisy values standardized, then two branches whose sum is added to the noisy values,
//! a residual:
//! - `linear`: one convolution, a multi-channel FIR filter (each joint's cleaned place may
//!   draw on every joint's neighbouring frames, which a per-channel filter cannot);
//! - `deep.0 .. deep.{n-1}`: convolutions with ELU between them, for what depends on the
//!   motion itself (how much a joint moves, and so how much of its change is noise).
//!
//! The `linear` branch starts at zero (or as a Gaussian low-pass,
//! [`Denoiser::starting_as_gaussian`]) and the last `deep` layer at zero, so an untrained
//! denoiser returns its input (or the low-passed input).

use crate::adam::{Adam, AdamConfig};
use crate::model::Parameters;
use crate::rng::Rng;
use crate::safetensors::{self, SafetensorsError};
use crate::scalar::Scalar;
use crate::tape::{Tape, Var};
use ndarray::{Array2, ArrayD, ArrayView2, Axis, IxDyn};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The sizes of a [`Denoiser`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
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
        Ok(())
    }

    /// Each convolution: name, input and output channels, kernel.
    fn layers(&self) -> Vec<(String, usize, usize, usize)> {
        let mut layers = vec![(
            "linear".to_string(),
            self.channels,
            self.channels,
            self.linear_kernel,
        )];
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
                0 => 0.0,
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
        let weight = &mut self.params.tensors_mut()[0];
        weight.fill(T::zero());
        for (c, &deviation) in self.std.iter().enumerate() {
            for (k, tap) in taps.iter().enumerate() {
                let identity = if k == kernel / 2 { 1.0 } else { 0.0 };
                weight[[c, c, k]] = T::from_f64(f64::from(deviation) * (tap / total - identity));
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
    /// its gradient, and the filter's taps are many.
    pub fn fit_linear_branch(
        &mut self,
        clean: &[(ArrayView2<'_, f32>, usize)],
        noise_variance: f64,
        frame_step: usize,
    ) -> Result<(), String> {
        let channels = self.config.channels;
        let kernel = self.config.linear_kernel;
        let half = kernel / 2;
        let inputs = channels * kernel;
        let std: Vec<f64> = self.std.iter().map(|&s| f64::from(s)).collect();
        let mean: Vec<f64> = self.mean.iter().map(|&m| f64::from(m)).collect();
        // Rows of the design (standardized taps, index c' * kernel + k) and targets, a block
        // at a time into the sums.
        const BLOCK: usize = 2048;
        let mut uu = Array2::<f64>::zeros((inputs, inputs));
        let mut uy = Array2::<f64>::zeros((inputs, channels));
        let (mut u_sum, mut y_sum) = (vec![0.0; inputs], vec![0.0; channels]);
        let mut count = 0usize;
        let mut design = Array2::<f64>::zeros((BLOCK, inputs));
        let mut targets = Array2::<f64>::zeros((BLOCK, channels));
        let mut filled = 0;
        let flush = |design: &Array2<f64>,
                     targets: &Array2<f64>,
                     rows: usize,
                     uu: &mut Array2<f64>,
                     uy: &mut Array2<f64>| {
            let d = design.slice_axis(Axis(0), ndarray::Slice::from(..rows));
            let y = targets.slice_axis(Axis(0), ndarray::Slice::from(..rows));
            crate::matmul::product_into(1.0, d.t(), d, 1.0, uu.view_mut());
            crate::matmul::product_into(1.0, d.t(), y, 1.0, uy.view_mut());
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
                        let v = (f64::from(window[[t + k - half, c]]) - mean[c]) / std[c];
                        row[c * kernel + k] = v;
                        u_sum[c * kernel + k] += v;
                    }
                    let y = f64::from(window[[t, c]]);
                    targets[[filled, c]] = y;
                    y_sum[c] += y;
                }
                filled += 1;
                count += 1;
                if filled == BLOCK {
                    flush(&design, &targets, filled, &mut uu, &mut uy);
                    filled = 0;
                }
            }
        }
        flush(&design, &targets, filled, &mut uu, &mut uy);
        if count <= inputs {
            return Err(format!(
                "{count} samples for a filter of {inputs} taps: more windows are needed"
            ));
        }
        // Covariances about the means, the noise's variance (standardized) on the diagonal.
        let n = count as f64;
        let u_mean: Vec<f64> = u_sum.iter().map(|v| v / n).collect();
        let y_mean: Vec<f64> = y_sum.iter().map(|v| v / n).collect();
        for i in 0..inputs {
            for j in 0..inputs {
                uu[[i, j]] = uu[[i, j]] / n - u_mean[i] * u_mean[j];
            }
            uu[[i, i]] += noise_variance / (std[i / kernel] * std[i / kernel]);
            for c in 0..channels {
                uy[[i, c]] = uy[[i, c]] / n - u_mean[i] * y_mean[c];
            }
        }
        // A ridge of a millionth of the mean variance keeps the solve well posed when
        // channels move together exactly (a joint fixed to another).
        let ridge = 1e-6 * (0..inputs).map(|i| uu[[i, i]]).sum::<f64>() / inputs as f64;
        for i in 0..inputs {
            uu[[i, i]] += ridge;
        }
        let weights = solve_symmetric(uu, uy)?;
        // The prediction is sum W u + (y_mean - W u_mean); `linear` adds to the noisy value,
        // s u_centre + m, so the identity comes off the centre tap and the mean off the bias.
        let (w, b) = {
            let tensors = self.params.tensors_mut();
            let mut w = std::mem::take(&mut tensors[0]);
            let mut b = std::mem::take(&mut tensors[1]);
            for c in 0..channels {
                let mut bias = y_mean[c] - mean[c];
                for i in 0..inputs {
                    let (from, k) = (i / kernel, i % kernel);
                    let identity = if from == c && k == half { std[c] } else { 0.0 };
                    w[[c, from, k]] = T::from_f64(weights[[i, c]] - identity);
                    bias -= weights[[i, c]] * u_mean[i];
                }
                b[[c]] = T::from_f64(bias);
            }
            (w, b)
        };
        let tensors = self.params.tensors_mut();
        tensors[0] = w;
        tensors[1] = b;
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
        self.params
            .tensors()
            .iter()
            .map(|t| {
                if trainable {
                    tape.param(t)
                } else {
                    tape.constant(t)
                }
            })
            .collect()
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

    /// The cleaned values, `(batch, frames, channels)`: `noisy` plus both branches of
    /// `standardized` (the same values through [`Denoiser::standardize`]), both given
    /// [`Denoiser::pad`]ded and the answer cropped back to the frames before padding. With
    /// `noise_input`, `level (batch, padded frames, 1)` is each window's noise level
    /// ([`Denoiser::noise_levels`]), which the deep branch reads beside `standardized`.
    pub fn forward(
        &self,
        tape: &mut Tape<'_, T>,
        vars: &[Var],
        noisy: Var,
        standardized: Var,
        level: Option<Var>,
    ) -> Var {
        let reach = self.reach();
        let shape = tape.value(noisy).shape().to_vec();
        let frames = shape[1] - 2 * reach;
        let mut out = tape.conv1d(standardized, vars[0], vars[1]);
        if self.config.layers > 0 {
            let mut h = match (self.config.noise_input, level) {
                (false, _) => standardized,
                (true, Some(level)) => {
                    // Channels side by side: as (batch x frames) rows, then back.
                    let rows = shape[0] * shape[1];
                    let a = tape.reshape(standardized, &[rows, shape[2]]);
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
                h = tape.conv1d(h, vars[2 + 2 * layer], vars[3 + 2 * layer]);
            }
            out = tape.add(out, h);
        }
        let sum = tape.add(noisy, out);
        tape.frames(sum, reach, frames)
    }

    /// Each window's noise level ([`noise_estimate`] over its first `real[w]` frames) as a
    /// channel of `frames` values, `(batch, frames, 1)`.
    pub fn noise_levels(&self, noisy: &ArrayD<T>, real: &[usize], frames: usize) -> ArrayD<T> {
        let batch = noisy.shape()[0];
        let mut out = ArrayD::zeros(IxDyn(&[batch, frames, 1]));
        for (w, &r) in real.iter().enumerate().take(batch) {
            let window = noisy
                .index_axis(Axis(0), w)
                .into_dimensionality::<ndarray::Ix2>()
                .expect("(frames, channels)");
            let level = noise_estimate(window.slice_axis(Axis(0), ndarray::Slice::from(..r)));
            out.index_axis_mut(Axis(0), w).fill(T::from_f64(level));
        }
        out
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
        let level = self
            .config
            .noise_input
            .then(|| self.noise_levels(&batch, &[frames], frames + 2 * self.reach()));
        let batch = self.pad(&batch);
        let standardized = self.standardize(&batch);
        let mut tape = Tape::new();
        let vars = self.record(&mut tape, false);
        let (noisy, standardized) = (tape.input(batch, false), tape.input(standardized, false));
        let level = level.map(|l| tape.input(l, false));
        let out = self.forward(&mut tape, &vars, noisy, standardized, level);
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

/// A denoiser's training run: Adam on windows of clean values, each corrupted afresh at every
/// step by Gaussian noise of an RMS length drawn evenly from 0 to `noise_max_cm` (per joint of
/// three channels; per channel `cm / sqrt(3)`), so that it learns to leave clean capture
/// alone as well as to clean noisy capture.
#[derive(Debug, Clone)]
pub struct DenoiserTraining {
    /// The denoiser being trained.
    pub model: Denoiser<f32>,
    /// Adam and its moments.
    pub adam: Adam<f32>,
    /// The largest noise drawn, cm RMS per joint.
    pub noise_max_cm: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Whether the `linear` branch stays as it is (solved by
    /// [`Denoiser::fit_linear_branch`]) while the `deep` branch trains: Adam's first steps
    /// move each weight by about the learning rate, and over the linear branch's many taps
    /// that undid the solved filter (on Bandai, 0.484 -> 0.530 cm after an epoch at 1e-3).
    pub freeze_linear: bool,
}

impl DenoiserTraining {
    /// A run from `model` with fresh Adam moments.
    pub fn new(model: Denoiser<f32>, adam: AdamConfig, noise_max_cm: f64, seed: u64) -> Self {
        let adam = Adam::new(&model.params, adam);
        DenoiserTraining {
            model,
            adam,
            noise_max_cm,
            seed,
            freeze_linear: false,
        }
    }

    /// One Adam step on `clean (batch, frames, channels)`, whose windows' first `real[w]`
    /// frames are motion (the rest are left out of the loss); returns the mean squared error
    /// (cm² per channel) before the step. The noise depends on the seed and Adam's step count
    /// alone.
    pub fn step(&mut self, clean: ArrayD<f32>, real: &[usize]) -> f64 {
        let stream = self.seed.rotate_left(23) ^ self.adam.step.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let mut rng = Rng::new(stream);
        let mut noisy = clean.clone();
        for mut window in noisy.axis_iter_mut(Axis(0)) {
            let sigma = rng.uniform_in(0.0, self.noise_max_cm) / 3f64.sqrt();
            window.mapv_inplace(|v| v + (sigma * rng.normal()) as f32);
        }
        let padded_frames = noisy.shape()[1] + 2 * self.model.reach();
        let level = self
            .model
            .config
            .noise_input
            .then(|| self.model.noise_levels(&noisy, real, padded_frames));
        let noisy = self.model.pad(&noisy);
        let standardized = self.model.standardize(&noisy);
        let (loss, grads) = {
            let mut tape = Tape::new();
            let vars = self.model.record(&mut tape, true);
            let noisy = tape.input(noisy, false);
            let standardized = tape.input(standardized, false);
            let level = level.map(|l| tape.input(l, false));
            let target = tape.input(clean, false);
            let out = self
                .model
                .forward(&mut tape, &vars, noisy, standardized, level);
            let loss = tape.mse_over_frames(out, target, real);
            let mut gradients = tape.backward(loss);
            // The linear branch's weight and bias come first; frozen, their gradient is zero,
            // and so is every Adam step of theirs.
            let frozen = if self.freeze_linear { 2 } else { 0 };
            let grads: Vec<ArrayD<f32>> = vars
                .iter()
                .zip(self.model.params.tensors())
                .enumerate()
                .map(|(i, (&v, t))| match gradients.take(v) {
                    Some(g) if i >= frozen => g,
                    _ => ArrayD::zeros(t.raw_dim()),
                })
                .collect();
            (
                f64::from(tape.value(loss).first().copied().unwrap_or(f32::NAN)),
                grads,
            )
        };
        self.adam.update(&mut self.model.params, &grads);
        loss
    }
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

/// The `format` metadata of a denoiser's `.safetensors` file.
const DENOISER_FORMAT: &str = "mocap-nn denoiser 1";

#[derive(Serialize, Deserialize)]
struct Standardization {
    mean: Vec<f32>,
    std: Vec<f32>,
}

impl Denoiser<f32> {
    /// Writes the weights under their names (a PyTorch module with `linear` and `deep.i`
    /// `Conv1d` layers loads them) and JSON metadata: `format`, `config`, `stats` (the input's
    /// standardization) and `training` (what the caller says about the run), atomically.
    pub fn save(&self, path: &Path, training: &str) -> Result<(), SafetensorsError> {
        let mut metadata = BTreeMap::new();
        metadata.insert("format".to_string(), DENOISER_FORMAT.to_string());
        metadata.insert(
            "config".to_string(),
            serde_json::to_string(&self.config).expect("a config is JSON"),
        );
        metadata.insert(
            "stats".to_string(),
            serde_json::to_string(&Standardization {
                mean: self.mean.clone(),
                std: self.std.clone(),
            })
            .expect("numbers are JSON"),
        );
        metadata.insert("training".to_string(), training.to_string());
        let tensors: Vec<(&str, &ArrayD<f32>)> = self
            .params
            .names()
            .iter()
            .map(String::as_str)
            .zip(self.params.tensors())
            .collect();
        safetensors::write(path, &tensors, &metadata)
    }

    /// Reads a denoiser written by [`Denoiser::save`], checking its names and shapes; also
    /// returns its `training` metadata.
    pub fn load(path: &Path) -> Result<(Denoiser<f32>, String), SafetensorsError> {
        let bad = |what: String| SafetensorsError::Format {
            path: path.to_path_buf(),
            what,
        };
        let mut file = safetensors::read::<f32>(path)?;
        let metadata = std::mem::take(&mut file.metadata);
        let meta = |key: &str| metadata.get(key).cloned();
        if meta("format").as_deref() != Some(DENOISER_FORMAT) {
            return Err(bad(format!(
                "not a denoiser: metadata format is not {DENOISER_FORMAT:?}"
            )));
        }
        let config: DenoiserConfig =
            serde_json::from_str(&meta("config").ok_or_else(|| bad("no config".into()))?)
                .map_err(|e| bad(format!("config: {e}")))?;
        let stats: Standardization =
            serde_json::from_str(&meta("stats").ok_or_else(|| bad("no stats".into()))?)
                .map_err(|e| bad(format!("stats: {e}")))?;
        // A file lists its tensors by name; the model wants them in layer order.
        let mut names = Vec::new();
        let mut tensors = Vec::new();
        for (name, ..) in config.layers() {
            for part in ["weight", "bias"] {
                let name = format!("{name}.{part}");
                let tensor = file.take(&name).ok_or_else(|| bad(format!("no {name}")))?;
                names.push(name);
                tensors.push(tensor);
            }
        }
        if let Some((extra, _)) = file.tensors.first() {
            return Err(bad(format!("{extra} is not a layer of the denoiser")));
        }
        let model = Denoiser::from_params(
            config,
            Parameters::new(names, tensors),
            stats.mean,
            stats.std,
        )
        .map_err(bad)?;
        Ok((model, meta("training").unwrap_or_default()))
    }
}
