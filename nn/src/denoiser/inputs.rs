//! What the denoiser's forward pass reads, as arrays and as variables on a tape.

use ndarray::{Array2, ArrayD};

use super::BankBlend;
use crate::scalar::Scalar;
use crate::tape::{Tape, Var};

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
    /// How the bank blended its filters, per window ([`Denoiser::bank_blends`]); empty
    /// without a bank.
    pub blends: Vec<Vec<(usize, BankBlend)>>,
    /// The noise's covariances by lag that the bank read on each window
    /// ([`Denoiser::window_noise_covariances`]); empty without a bank.
    pub noise_lags: Vec<Vec<Array2<f64>>>,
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
