//! The noise on a clip as it is over time: its covariance across channels at each lag, read
//! from the clip's spectrum. White noise is the same at every frequency and uncorrelated
//! from frame to frame, and [`super::noise_covariance`] reads it from fourth differences,
//! which see only the fastest motion. Capture smoothed on the way (markers filtered in the
//! capture software, a video pose estimate) carries noise whose power sits where the motion's
//! does and is correlated over frames; its fourth differences are nearly clean, so the bank
//! took such a clip for clean. Here the spectrum above [`NOISE_BAND_FROM_HZ`],
//! where clean motion has little power, is read directly: what it holds beyond the white
//! floor is taken for noise, and held at its level there down to 0 Hz, where noise cannot be
//! told from motion.
//!
//! Two guards keep clean motion out of it, each chosen by `eval` on clips the filters were
//! never solved on (ARCHITECTURE.md, mocap-nn):
//! - each bin's level is the median point's (x, y and z together) times the points: noise is
//!   on every joint, a clean clip's fast motion (a foot striking, a hand's swing) on a few;
//! - the level held under the band is the least of its means over
//!   [`NOISE_HOLD_BANDS_HZ`]: noise smoothed on the way is about flat there, and motion's
//!   power falls with frequency.

use ndarray::{Array2, ArrayView2, Axis};

use crate::scalar::Scalar;

/// Frames of each stretch whose spectrum is read (2.1 s at 60 fps, 0.47 Hz a bin), every
/// half of that, Hann-windowed (Welch's method).
pub const SPECTRUM_SEGMENT_FRAMES: usize = 128;

/// Above this (Hz at 60 fps) a clean clip's joints hold little motion: measured,
/// clean capture's hips under 0.05 cm between 8 and 15 Hz, and 1 cm of noise smoothed at
/// 15 Hz over 0.17 there.
pub const NOISE_BAND_FROM_HZ: f64 = 8.0;

/// The edges of the bands (Hz at 60 fps) whose least mean excess stands for the noise under
/// [`NOISE_BAND_FROM_HZ`].
pub const NOISE_HOLD_BANDS_HZ: [f64; 4] = [8.0, 10.0, 12.0, 14.0];

/// The pipeline's frame rate, which the bands are in.
const FPS: f64 = 60.0;

/// The noise's covariance across channels at lags 0 to `max_lag` frames, `lags[l][a][b]`
/// being E[n_a(t + l) n_b(t)] (cm²): the white floor ([`super::noise_covariance`], at lag
/// 0 alone) plus the spectrum's excess over it above [`NOISE_BAND_FROM_HZ`], held under it
/// at the least mean excess of [`NOISE_HOLD_BANDS_HZ`], spread across channels as the
/// band's power beyond the floor is. The spectrum is Welch's over stretches of
/// [`SPECTRUM_SEGMENT_FRAMES`] of the values' first differences (which keeps the slow
/// motion's power from leaking into the band), the stretches whose band is over
/// [`super::NOISE_TRIM`] times the median power left out, as fast motion; each bin's level
/// is the median point's (channels 3p to 3p + 2; single channels where they are not in
/// threes) times the points. A clip shorter than a stretch gets the white floor alone.
pub fn noise_lag_covariances<T: Scalar>(
    values: ArrayView2<'_, T>,
    max_lag: usize,
) -> Vec<Array2<f64>> {
    let white = super::noise_covariance(values);
    let channels = values.ncols();
    let mut lags = vec![Array2::<f64>::zeros((channels, channels)); max_lag + 1];
    lags[0].assign(&white);
    let Some(band) = BandSpectrum::read(values) else {
        return lags;
    };
    let floor = white.diag().sum();
    let excess: Vec<f64> = band.level.iter().map(|&p| (p - floor).max(0.0)).collect();
    let mean_over = |pair: &[f64]| {
        let (lo, hi) = (bin_of(pair[0]), bin_of(pair[1]));
        excess[lo - band.from..hi - band.from].iter().sum::<f64>() / (hi - lo) as f64
    };
    let held = NOISE_HOLD_BANDS_HZ
        .windows(2)
        .map(mean_over)
        .fold(f64::INFINITY, f64::min);
    // The excess's spread across channels: the band's cross-spectrum less the white floor's
    // share of it.
    let excess_cross = &band.cross - &(&white * band.level.len() as f64);
    let excess_total = excess_cross.diag().sum();
    if excess.iter().all(|&e| e <= 0.0) || excess_total <= 0.0 {
        return lags;
    }
    let spread = excess_cross / excess_total;
    let n = SPECTRUM_SEGMENT_FRAMES;
    let excess_at = |k: usize| k.checked_sub(band.from).map_or(held, |b| excess[b]);
    for (l, lag) in lags.iter_mut().enumerate() {
        // The inverse transform of a real, even spectrum over the whole circle of n bins.
        let c: f64 = (0..=n / 2)
            .map(|k| {
                let weight = if k == 0 || k == n / 2 { 1.0 } else { 2.0 };
                let angle = std::f64::consts::TAU * (k * l) as f64 / n as f64;
                weight * excess_at(k) * angle.cos()
            })
            .sum();
        lag.scaled_add(c / n as f64, &spread);
    }
    lags
}

/// The bin of [`SPECTRUM_SEGMENT_FRAMES`] at `hz`.
fn bin_of(hz: f64) -> usize {
    (hz * SPECTRUM_SEGMENT_FRAMES as f64 / FPS).round() as usize
}

/// Welch's spectrum of a clip's values above [`NOISE_BAND_FROM_HZ`], per value and frame
/// (a white noise of variance v per channel reads v x channels in every bin of `level`).
struct BandSpectrum {
    /// The first bin read.
    from: usize,
    /// The power over channels at each bin from `from` to the highest: the median point's
    /// times the points.
    level: Vec<f64>,
    /// The band's cross-spectrum, summed over its bins: how its power is spread across
    /// channels.
    cross: Array2<f64>,
}

impl BandSpectrum {
    fn read<T: Scalar>(values: ArrayView2<'_, T>) -> Option<BandSpectrum> {
        let n = SPECTRUM_SEGMENT_FRAMES;
        let (frames, channels) = values.dim();
        if frames < n + 1 {
            return None;
        }
        let differences = Array2::from_shape_fn((frames - 1, channels), |(t, c)| {
            values[[t + 1, c]].to_f64() - values[[t, c]].to_f64()
        });
        let hann: Vec<f64> = (0..n)
            .map(|t| 0.5 - 0.5 * (std::f64::consts::TAU * t as f64 / n as f64).cos())
            .collect();
        let energy: f64 = hann.iter().map(|w| w * w).sum();
        let from = bin_of(NOISE_BAND_FROM_HZ);
        let bins = n / 2 + 1 - from;
        // Each bin's windowed cosine and sine over the stretch, scaled so that a white noise
        // of variance v on the values reads v: the window's energy, and what differencing
        // does to the bin's power, |1 - e^{-iw}|² = 2 - 2 cos w.
        let basis: Vec<(Vec<f64>, Vec<f64>)> = (from..=n / 2)
            .map(|k| {
                let w = std::f64::consts::TAU * k as f64 / n as f64;
                let scale = (energy * (2.0 - 2.0 * w.cos())).sqrt();
                (
                    (0..n)
                        .map(|t| hann[t] * (w * t as f64).cos() / scale)
                        .collect(),
                    (0..n)
                        .map(|t| hann[t] * (w * t as f64).sin() / scale)
                        .collect(),
                )
            })
            .collect();
        let transform = |start: usize| {
            let stretch = differences.slice_axis(Axis(0), ndarray::Slice::from(start..start + n));
            let mut re = Array2::zeros((bins, channels));
            let mut im = Array2::zeros((bins, channels));
            for (b, (cos, sin)) in basis.iter().enumerate() {
                for (c, column) in stretch.columns().into_iter().enumerate() {
                    re[[b, c]] = column.iter().zip(cos).map(|(v, w)| v * w).sum::<f64>();
                    im[[b, c]] = column.iter().zip(sin).map(|(v, w)| v * w).sum::<f64>();
                }
            }
            (re, im)
        };
        let transforms: Vec<(Array2<f64>, Array2<f64>)> = (0..)
            .map(|i| i * n / 2)
            .take_while(|&start| start + n < frames)
            .map(transform)
            .collect();
        let powers: Vec<f64> = transforms
            .iter()
            .map(|(re, im)| re.iter().chain(im.iter()).map(|v| v * v).sum())
            .collect();
        let limit = super::noise::trim_limit(&powers);
        let kept: Vec<&(Array2<f64>, Array2<f64>)> = transforms
            .iter()
            .zip(&powers)
            .filter(|&(_, &p)| p <= limit)
            .map(|(t, _)| t)
            .collect();
        let count = kept.len() as f64;
        // Each bin's power on each channel, and the band's cross-spectrum.
        let mut power = Array2::<f64>::zeros((bins, channels));
        let mut cross = Array2::<f64>::zeros((channels, channels));
        for (re, im) in kept {
            power += &(re * re + im * im);
            cross += &re.t().dot(re);
            cross += &im.t().dot(im);
        }
        power /= count;
        cross /= count;
        let width = if channels % 3 == 0 { 3 } else { 1 };
        let points = channels / width;
        let level = power
            .rows()
            .into_iter()
            .map(|row| {
                let mut by_point: Vec<f64> = row
                    .exact_chunks(width)
                    .into_iter()
                    .map(|point| point.sum())
                    .collect();
                let (_, median, _) = by_point.select_nth_unstable_by(points / 2, f64::total_cmp);
                *median * points as f64
            })
            .collect();
        Some(BandSpectrum { from, level, cross })
    }
}
