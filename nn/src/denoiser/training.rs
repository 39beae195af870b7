//! Training the denoiser's deep branch with Adam on freshly corrupted windows.

use super::Denoiser;
use crate::adam::{Adam, AdamConfig};
use crate::rng::Rng;
use crate::tape::Tape;
use ndarray::{ArrayD, Axis};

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
        let inputs = self.model.inputs(&noisy, real);
        let (loss, grads) = {
            let mut tape = Tape::new();
            let vars = self.model.record(&mut tape, true);
            let recorded = inputs.record(&mut tape);
            let target = tape.input(clean, false);
            let out = self.model.forward(&mut tape, &vars, &recorded);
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
