//! A standard low-pass filter for capture noise: second-order Butterworth, run forward and
//! backward (zero phase, as `scipy.signal.filtfilt` runs it), the filter biomechanics applies
//! to marker trajectories. The reference peer of a network that claims to clean noisy capture.
//! [`white_noise_deviation`] says how much white noise a signal carries, from its power above
//! a third of the frame rate, where captured human motion has next to none; [`jittered`]
//! adds such noise to joint positions, as `eval --jitter` corrupts a source.

use mocap_skeleton::Positions;

/// A biquad's coefficients (b0, b1, b2, a1, a2; a0 = 1).
fn butterworth(cutoff_hz: f64, fps: f64) -> [f64; 5] {
    // Bilinear transform with the cutoff pre-warped.
    let k = (std::f64::consts::PI * cutoff_hz / fps).tan();
    let q = std::f64::consts::FRAC_1_SQRT_2;
    let norm = 1.0 / (1.0 + k / q + k * k);
    let b0 = k * k * norm;
    [
        b0,
        2.0 * b0,
        b0,
        2.0 * (k * k - 1.0) * norm,
        (1.0 - k / q + k * k) * norm,
    ]
}

/// One pass of the biquad over `signal`, started as if the signal had stood at its first
/// value forever (no step at the start).
fn pass(signal: &mut [f64], [b0, b1, b2, a1, a2]: [f64; 5]) {
    let Some(&first) = signal.first() else {
        return;
    };
    let (mut x1, mut x2, mut y1, mut y2) = (first, first, first, first);
    for v in signal.iter_mut() {
        let x = *v;
        let y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
        (x2, x1, y2, y1) = (x1, x, y1, y);
        *v = y;
    }
}

/// `positions` (canonical joints per frame) with every coordinate low-passed at `cutoff_hz`:
/// a second-order Butterworth run forward and then backward, so nothing lags.
///
/// # Panics
/// When the cutoff is not between 0 and half of `fps`.
#[track_caller]
pub fn low_pass(positions: &[Positions], cutoff_hz: f64, fps: f64) -> Vec<Positions> {
    let coefficients = checked_butterworth(cutoff_hz, fps);
    let mut out = positions.to_vec();
    let mut signal = vec![0.0; positions.len()];
    for j in 0..mocap_skeleton::JOINT_COUNT {
        for axis in 0..3 {
            for (s, p) in signal.iter_mut().zip(positions) {
                *s = p[j][axis];
            }
            both_ways(&mut signal, coefficients);
            for (o, s) in out.iter_mut().zip(&signal) {
                o[j][axis] = *s;
            }
        }
    }
    out
}

/// One signal (a value per frame) low-passed as [`low_pass`] does each coordinate; a signal
/// of fewer than two values has nothing to filter and comes back as it is.
///
/// # Panics
/// When the cutoff is not between 0 and half of `fps`.
#[track_caller]
pub fn low_pass_signal(signal: &[f64], cutoff_hz: f64, fps: f64) -> Vec<f64> {
    let coefficients = checked_butterworth(cutoff_hz, fps);
    let mut out = signal.to_vec();
    if out.len() > 1 {
        both_ways(&mut out, coefficients);
    }
    out
}

#[track_caller]
fn checked_butterworth(cutoff_hz: f64, fps: f64) -> [f64; 5] {
    assert!(
        cutoff_hz > 0.0 && cutoff_hz < fps / 2.0,
        "the cutoff must be between 0 and half the frame rate"
    );
    butterworth(cutoff_hz, fps)
}

/// The biquad forward, then backward: zero phase.
fn both_ways(signal: &mut [f64], coefficients: [f64; 5]) {
    pass(signal, coefficients);
    signal.reverse();
    pass(signal, coefficients);
    signal.reverse();
}

/// The filter's cutoff for `eval --jitter`'s filtered baseline: chosen once, on 24 Bandai clips
/// of the validation split with 1 cm of jitter, as the one (of 3, 4, 6, 8 and 10 Hz) whose
/// baseline stood nearest the clean source's (ARCHITECTURE.md).
pub const EVAL_CUTOFF_HZ: f64 = 6.0;

/// The band (as a share of `fps`) above which [`white_noise_deviation`] takes a signal's power
/// for noise: 20 Hz at 60 fps, two thirds of the way to half the frame rate. Human motion as
/// captured has next to none there (measured on the Hips of 30 Bandai and 13 CMU
/// clips: a thousandth of the power of 1 cm of jitter between 20 and 30 Hz).
const NOISE_BAND_SHARE: f64 = 1.0 / 3.0;

/// An estimate of the deviation of white noise on `signal` (a value per frame at `fps`): its
/// power above `NOISE_BAND_SHARE` (a third) of `fps` (what [`low_pass_signal`] at that cutoff takes
/// away), over the share of white noise's power the same filter takes away. The first and
/// last sixth of a second are left out: there the filter starts from a standstill that a
/// clip begun in motion does not have. 0 for a signal too short to have a middle.
pub fn white_noise_deviation(signal: &[f64], fps: f64) -> f64 {
    let edge = (fps / 6.0).ceil() as usize;
    if signal.len() <= 2 * edge {
        return 0.0;
    }
    let cutoff = NOISE_BAND_SHARE * fps;
    let low = low_pass_signal(signal, cutoff, fps);
    let middle = edge..signal.len() - edge;
    let power = signal[middle.clone()]
        .iter()
        .zip(&low[middle.clone()])
        .map(|(s, l)| (s - l) * (s - l))
        .sum::<f64>()
        / middle.len() as f64;
    (power / white_share_above(butterworth(cutoff, fps))).sqrt()
}

/// The deviation of white noise on signals (one value per frame each), from the median
/// absolute fourth difference of all of them together: white noise of deviation s gives
/// fourth differences of deviation sqrt(70) s, and the median leaves out the fast steps of
/// the motion itself, which [`white_noise_deviation`]'s power above a band does not. Zero
/// where no signal has five frames.
pub fn fourth_difference_noise(signals: &[Vec<f64>]) -> f64 {
    let mut differences: Vec<f64> = (signals.iter())
        .flat_map(|h| h.windows(5))
        .map(|w| (w[0] - 4.0 * w[1] + 6.0 * w[2] - 4.0 * w[3] + w[4]).abs())
        .collect();
    if differences.is_empty() {
        return 0.0;
    }
    let middle = differences.len() / 2;
    let (_, median, _) = differences.select_nth_unstable_by(middle, f64::total_cmp);
    // The median of |N(0, 1)| is 0.6745.
    *median / (0.674_489_75 * 70f64.sqrt())
}

/// [`fourth_difference_noise`] of every coordinate of every joint of `positions`: the
/// deviation (cm) of white capture noise on each coordinate.
pub fn position_noise(positions: &[Positions]) -> f64 {
    let signals: Vec<Vec<f64>> = (0..mocap_skeleton::JOINT_COUNT)
        .flat_map(|j| (0..3).map(move |axis| (j, axis)))
        .map(|(j, axis)| positions.iter().map(|p| p[j][axis]).collect())
        .collect();
    fourth_difference_noise(&signals)
}

/// [`jittered`] with noise that is not white in time: the same draws low-passed at `band_hz`
/// (Hz at `fps`, a Butterworth run both ways) and scaled back to displacements of RMS length
/// `cm` over the clip. The noise of a capture smoothed on the way (markers or a video pose
/// estimate filtered in the capture software) is of this kind: its power sits where the
/// motion's does. `band_hz` 0 (or below) is [`jittered`] itself.
///
/// # Panics
/// When `band_hz` is above 0 and not under half of `fps`.
pub fn coloured_jitter(
    positions: &[Positions],
    cm: f64,
    band_hz: f64,
    fps: f64,
    normal: impl FnMut() -> f64,
) -> Vec<Positions> {
    if band_hz <= 0.0 {
        return jittered(positions, cm, normal);
    }
    let still = vec![
        [mocap_skeleton::nalgebra::Vector3::zeros(); mocap_skeleton::JOINT_COUNT];
        positions.len()
    ];
    let noise = low_pass(&jittered(&still, cm, normal), band_hz, fps);
    let count = (noise.len() * mocap_skeleton::JOINT_COUNT).max(1) as f64;
    let rms = (noise
        .iter()
        .flatten()
        .map(|v| v.norm_squared())
        .sum::<f64>()
        / count)
        .sqrt();
    let scale = if rms > 0.0 { cm / rms } else { 0.0 };
    positions
        .iter()
        .zip(&noise)
        .map(|(frame, shake)| std::array::from_fn(|j| frame[j] + shake[j] * scale))
        .collect()
}

/// `positions` with every coordinate of every joint moved by Gaussian noise of deviation
/// `cm / sqrt(3)`: displacements of RMS length `cm`. `normal` draws standard normal values
/// (a seeded generator), x, y, z of each joint in turn, frame by frame.
pub fn jittered(
    positions: &[Positions],
    cm: f64,
    mut normal: impl FnMut() -> f64,
) -> Vec<Positions> {
    let sigma = cm / 3f64.sqrt();
    positions
        .iter()
        .map(|frame| {
            frame.map(|p| {
                p + mocap_skeleton::nalgebra::Vector3::new(
                    normal() * sigma,
                    normal() * sigma,
                    normal() * sigma,
                )
            })
        })
        .collect()
}

/// The share of white noise's power that the biquad `coefficients` run both ways take away:
/// the mean over frequency of (1 - |H|^2)^2, |H|^2 being the zero-phase pair's response.
fn white_share_above([b0, b1, b2, a1, a2]: [f64; 5]) -> f64 {
    const STEPS: usize = 4096;
    let response = |w: f64| {
        let z = |c0: f64, c1: f64, c2: f64| {
            let re = c0 + c1 * w.cos() + c2 * (2.0 * w).cos();
            let im = -c1 * w.sin() - c2 * (2.0 * w).sin();
            re * re + im * im
        };
        z(b0, b1, b2) / z(1.0, a1, a2)
    };
    (0..STEPS)
        .map(|k| {
            let w = std::f64::consts::PI * (k as f64 + 0.5) / STEPS as f64;
            (1.0 - response(w)).powi(2)
        })
        .sum::<f64>()
        / STEPS as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_skeleton::nalgebra::Vector3;

    #[test]
    fn coloured_jitter_has_its_size_and_its_band() {
        let clip = signal(1.0, 3000);
        let shake = |band_hz: f64| -> Vec<Positions> {
            let mut rng = mocap_nn::Rng::new(5);
            let moved = coloured_jitter(&clip, 1.0, band_hz, 60.0, || rng.normal());
            (moved.iter().zip(&clip))
                .map(|(a, b)| std::array::from_fn(|j| a[j] - b[j]))
                .collect()
        };
        let rms = |noise: &[Positions]| {
            let count = (noise.len() * mocap_skeleton::JOINT_COUNT) as f64;
            (noise
                .iter()
                .flatten()
                .map(|v| v.norm_squared())
                .sum::<f64>()
                / count)
                .sqrt()
        };
        // Band 0 is the white jitter, draw for draw.
        let mut rng = mocap_nn::Rng::new(5);
        assert_eq!(coloured_jitter(&clip, 1.0, 0.0, 60.0, || rng.normal()), {
            let mut rng = mocap_nn::Rng::new(5);
            jittered(&clip, 1.0, || rng.normal())
        });
        for band_hz in [4.0, 8.0, 12.0] {
            let noise = shake(band_hz);
            assert!(
                (rms(&noise) - 1.0).abs() < 1e-9,
                "{band_hz} Hz: {}",
                rms(&noise)
            );
            // Next to nothing above twice the band (a second-order filter run both ways
            // falls 24 dB an octave), where white noise has most of its power.
            let above = rms(&(noise.iter().zip(low_pass(&noise, 2.0 * band_hz, 60.0)))
                .map(|(n, l)| std::array::from_fn(|j| n[j] - l[j]))
                .collect::<Vec<Positions>>());
            assert!(
                above < 0.15,
                "{band_hz} Hz: {above} cm above twice the band"
            );
        }
        let white = shake(0.0);
        let above = rms(&(white.iter().zip(low_pass(&white, 16.0, 60.0)))
            .map(|(n, l)| std::array::from_fn(|j| n[j] - l[j]))
            .collect::<Vec<Positions>>());
        assert!(above > 0.6, "white noise: {above} cm above 16 Hz");
    }

    fn signal(frequency: f64, frames: usize) -> Vec<Positions> {
        (0..frames)
            .map(|t| {
                let v = (std::f64::consts::TAU * frequency * t as f64 / 60.0).sin();
                [Vector3::new(v, 2.0, -v); mocap_skeleton::JOINT_COUNT]
            })
            .collect()
    }

    #[test]
    fn passes_slow_motion_stops_fast_noise_and_does_not_lag() {
        // Constant coordinates stay, from the first frame.
        let slow = low_pass(&signal(1.0, 600), 6.0, 60.0);
        assert!(slow.iter().all(|p| (p[3].y - 2.0).abs() < 1e-9));
        // 1 Hz passes whole (Butterworth twice: |H|^2 = 1 / (1 + (f/fc)^4)) and in phase.
        let input = signal(1.0, 600);
        for t in 100..500 {
            let expected = input[t][0].x / (1.0 + (1.0f64 / 6.0).powi(4));
            assert!(
                (slow[t][0].x - expected).abs() < 2e-3,
                "{t}: {}",
                slow[t][0].x
            );
        }
        // 20 Hz, above the cutoff, is cut to about a hundredth.
        let fast = low_pass(&signal(20.0, 600), 6.0, 60.0);
        let peak = fast[100..500]
            .iter()
            .map(|p| p[0].x.abs())
            .fold(0.0, f64::max);
        assert!(peak < 0.02, "20 Hz left at {peak}");
    }

    #[test]
    fn white_noise_is_measured_under_motion_and_motion_alone_is_not_noise() {
        // A sway of 5 cm at 1.3 Hz and a bounce of 1 cm at 4 Hz, as Hips move: no noise.
        let motion: Vec<f64> = (0..1200)
            .map(|t| {
                let s = t as f64 / 60.0;
                5.0 * (std::f64::consts::TAU * 1.3 * s).sin()
                    + (std::f64::consts::TAU * 4.0 * s).sin()
            })
            .collect();
        let clean = white_noise_deviation(&motion, 60.0);
        assert!(clean < 0.01, "{clean}");
        for (seed, deviation) in [0.05, 0.3, 1.0].into_iter().enumerate() {
            let mut rng = mocap_nn::Rng::new(seed as u64);
            let noisy: Vec<f64> = motion
                .iter()
                .map(|m| m + deviation * rng.normal())
                .collect();
            let estimate = white_noise_deviation(&noisy, 60.0);
            assert!(
                (estimate / deviation - 1.0).abs() < 0.08,
                "{estimate} for {deviation}"
            );
        }
        // Too short to have a middle: nothing measured.
        assert!(white_noise_deviation(&motion[..20], 60.0) == 0.0);
    }

    #[test]
    fn one_signal_is_filtered_as_each_coordinate_is() {
        let positions = signal(3.5, 300);
        let filtered = low_pass(&positions, 6.0, 60.0);
        let x: Vec<f64> = positions.iter().map(|p| p[5].x).collect();
        let one = low_pass_signal(&x, 6.0, 60.0);
        for (a, b) in one.iter().zip(&filtered) {
            assert_eq!(a.to_bits(), b[5].x.to_bits());
        }
    }
}
