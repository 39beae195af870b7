//! The floor of captured motion that may carry noise.
//!
//! SPEC.md's floor is the lowest foot height of the clip, which [`floor_height`] reads as the
//! lowest of each contact point's height averaged over 9 frames. On a clean clip that is the
//! feet's own height. On noisy capture it is not: the lowest of many noisy averages is the
//! noise's deepest dip, most of all where the feet stand still for long, and every clip
//! grounded on it stands that much too high. With 1 cm of jitter (20 draws a clip) it fell
//! 0.45 cm on average on 30 Bandai validation clips (most stand in place), 0.18 on 24 runs,
//! 0.14 on 13 CMU clips; [`capture_floor`] leaves 0.10, 0.04 and 0.01 of that
//! (ARCHITECTURE.md, mocap-dataset).
//!
//! [`capture_floor`] takes that bias out, as a parametric bootstrap would: it estimates the
//! white noise on the contact points' heights from their fourth differences
//! ([`fourth_difference_noise`]), makes a
//! stand-in for the clean heights ([`stand_in`]), adds draws of such noise to it, and
//! subtracts from the raw floor how far the draws moved the stand-in's floor. On a clean clip
//! the estimated noise is next to nothing and the floor is [`floor_height`]'s.

use mocap_skeleton::{
    CONTACT_JOINTS, Positions, centred_means, floor_height, lowest_average_height,
};

use crate::filter::fourth_difference_noise;
use crate::hash::splitmix64_finish;

/// The half-widths (frames) of the centred windows [`stand_in`] chooses among.
pub const STAND_IN_HALF_WIDTHS: [usize; 5] = [2, 4, 8, 16, 32];

/// How many deviations of its mean a window's interval spans in [`stand_in`]'s rule.
pub const STAND_IN_INTERVAL: f64 = 2.0;

/// How many draws of noise the bias is averaged over.
pub const FLOOR_BIAS_DRAWS: usize = 16;

/// The floor of a clip (canonical joint positions at 60 fps, cm): [`floor_height`] less the
/// amount capture noise is expected to have lowered it (module docs). Deterministic; moving
/// the clip up or down moves its floor with it.
pub fn capture_floor(frames: &[Positions]) -> f64 {
    let raw = floor_height(frames);
    let heights: Vec<Vec<f64>> = CONTACT_JOINTS
        .iter()
        .map(|&j| frames.iter().map(|frame| frame[j].y).collect())
        .collect();
    let deviation = fourth_difference_noise(&heights);
    if !(deviation > 0.0 && raw.is_finite()) {
        return raw;
    }
    let stand_in: Vec<Vec<f64>> = heights.iter().map(|h| stand_in(h, deviation)).collect();
    let stand_in_floor = lowest_of(&stand_in);
    let mut normal = Normals::new(0x5eed_f100_2026);
    let mut drawn = stand_in.clone();
    let mut bias = 0.0;
    for _ in 0..FLOOR_BIAS_DRAWS {
        for (draw, clean) in drawn.iter_mut().zip(&stand_in) {
            for (value, height) in draw.iter_mut().zip(clean) {
                *value = height + deviation * normal.next();
            }
        }
        bias += lowest_of(&drawn) - stand_in_floor;
    }
    raw - bias / FLOOR_BIAS_DRAWS as f64
}

/// A stand-in for the clean signal under white noise of `deviation`: at each frame the mean
/// over the widest centred window ([`STAND_IN_HALF_WIDTHS`]) whose interval, the mean give or
/// take [`STAND_IN_INTERVAL`] of its deviations, meets those of all the narrower ones
/// (Katkovnik's intersection of confidence intervals). Where a foot stands still the windows
/// grow long and the noise averages away; where it moves they stay short and keep the motion.
/// A low-pass (a 3 Hz Butterworth) did worse: it rings under a heel's strike, and that dip
/// became the stand-in's floor (a CMU walk's right heel 1.2 cm under its clean floor).
pub fn stand_in(signal: &[f64], deviation: f64) -> Vec<f64> {
    let means = STAND_IN_HALF_WIDTHS.map(|half| centred_means(signal, half));
    let n = signal.len();
    (0..n)
        .map(|t| {
            let (mut low, mut high) = (f64::NEG_INFINITY, f64::INFINITY);
            let mut chosen = signal[t];
            for (half, mean) in STAND_IN_HALF_WIDTHS.iter().zip(&means) {
                let count = ((t + half + 1).min(n) - t.saturating_sub(*half)) as f64;
                let reach = STAND_IN_INTERVAL * deviation / count.sqrt();
                (low, high) = (low.max(mean[t] - reach), high.min(mean[t] + reach));
                if low > high {
                    break;
                }
                chosen = mean[t];
            }
            chosen
        })
        .collect()
}

/// [`floor_height`]'s rule over height signals, one per contact point.
fn lowest_of(heights: &[Vec<f64>]) -> f64 {
    (heights.iter())
        .map(|h| lowest_average_height(h))
        .fold(f64::INFINITY, f64::min)
}

/// Standard normal draws: splitmix64 and Box-Muller, so that the floor depends on nothing but
/// the clip. (Not `mocap_nn::Rng`, the project's generator for training: this crate sits
/// below mocap-nn and does not take its dependencies.)
struct Normals {
    state: u64,
    spare: Option<f64>,
}

impl Normals {
    fn new(seed: u64) -> Self {
        Normals {
            state: seed,
            spare: None,
        }
    }

    fn unit(&mut self) -> f64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        // In (0, 1]: never zero, whose logarithm Box-Muller takes.
        (splitmix64_finish(self.state) >> 11) as f64 / (1u64 << 53) as f64 + f64::EPSILON / 2.0
    }

    fn next(&mut self) -> f64 {
        if let Some(spare) = self.spare.take() {
            return spare;
        }
        let (u, v) = (self.unit(), self.unit());
        let radius = (-2.0 * u.ln()).sqrt();
        let angle = std::f64::consts::TAU * v;
        self.spare = Some(radius * angle.sin());
        radius * angle.cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_skeleton::nalgebra::Vector3;
    use proptest::prelude::*;

    /// Frames whose contact points have the given heights (one signal per point), every other
    /// joint at the origin.
    fn frames_of(heights: &[Vec<f64>; 4]) -> Vec<Positions> {
        (0..heights[0].len())
            .map(|t| {
                let mut frame = [Vector3::zeros(); mocap_skeleton::JOINT_COUNT];
                for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
                    frame[j].y = heights[k][t];
                }
                frame
            })
            .collect()
    }

    /// A walk's contact heights at 60 fps (cm): each foot stands still for 0.6 s of every
    /// 1 s stride, heel at 8 and toe at 3 cm, and swings up to 12 cm higher, the two feet half
    /// a stride apart; `floor` under them all.
    fn walking(seconds: f64, floor: f64) -> [Vec<f64>; 4] {
        let frames = (seconds * 60.0) as usize;
        let foot = |phase: f64, rest: f64| -> Vec<f64> {
            (0..frames)
                .map(|t| {
                    let s = (t as f64 / 60.0 + phase).fract();
                    let lift = if s < 0.6 {
                        0.0
                    } else {
                        6.0 * (1.0 - (std::f64::consts::TAU * (s - 0.6) / 0.4).cos())
                    };
                    floor + rest + lift
                })
                .collect()
        };
        [
            foot(0.0, 8.0),
            foot(0.0, 3.0),
            foot(0.5, 8.0),
            foot(0.5, 3.0),
        ]
    }

    /// A clip standing still: the heels at 8 cm and the toes at 3 above `floor`.
    fn standing(seconds: f64, floor: f64) -> [Vec<f64>; 4] {
        let frames = (seconds * 60.0) as usize;
        [8.0, 3.0, 8.0, 3.0].map(|rest| vec![floor + rest; frames])
    }

    fn with_noise(heights: &[Vec<f64>; 4], deviation: f64, seed: u64) -> [Vec<f64>; 4] {
        let mut rng = mocap_nn::Rng::new(seed);
        heights
            .clone()
            .map(|h| h.iter().map(|v| v + deviation * rng.normal()).collect())
    }

    #[test]
    fn a_clip_without_noise_keeps_the_lowest_foot_height() {
        for heights in [walking(10.0, 2.5), standing(5.0, -1.0)] {
            let frames = frames_of(&heights);
            assert_eq!(fourth_difference_noise(&heights).to_bits(), 0f64.to_bits());
            assert_eq!(
                capture_floor(&frames).to_bits(),
                floor_height(&frames).to_bits()
            );
        }
        assert_eq!(
            capture_floor(&frames_of(&walking(10.0, 2.5))).to_bits(),
            5.5f64.to_bits()
        );
        assert_eq!(capture_floor(&[]).to_bits(), f64::INFINITY.to_bits());
    }

    #[test]
    fn the_noise_is_read_through_the_motion() {
        // White noise of 0.577 cm a coordinate (1 cm RMS on a joint, as `eval --jitter 1`)
        // and of 0.1 cm, on a walk whose swings are fast motion of their own.
        for (deviation, seed) in [(0.577, 1), (0.1, 2)] {
            let noisy = with_noise(&walking(20.0, 0.0), deviation, seed);
            let read = fourth_difference_noise(&noisy);
            assert!(
                (read / deviation - 1.0).abs() < 0.05,
                "read {read} cm for {deviation}"
            );
        }
    }

    /// The mean and RMS of `floor(noisy) - truth` over 40 draws of white noise.
    fn floor_errors(
        heights: &[Vec<f64>; 4],
        truth: f64,
        deviation: f64,
        floor: fn(&[Positions]) -> f64,
    ) -> (f64, f64) {
        let errors: Vec<f64> = (0..40)
            .map(|seed| floor(&frames_of(&with_noise(heights, deviation, seed))) - truth)
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        (mean, rms)
    }

    #[test]
    fn capture_noise_does_not_sink_the_floor() {
        // The lowest noisy average is the noise's deepest dip, the more so the longer the feet
        // stand: 0.61 cm under the truth standing, 0.56 walking. The capture floor leaves
        // 0.16 and 0.25 cm of it and is nearer the truth on each draw too (RMS 0.21 and 0.29
        // against 0.62 and 0.57): the stand-in keeps some of the noise, whose own dips hide
        // part of the bias. On real clips it leaves a fifth: Bandai validation clips 0.45 ->
        // 0.10 cm, runs 0.18 -> 0.04, CMU 0.14 -> 0.01 below (ARCHITECTURE.md, mocap-dataset).
        for (name, heights, truth) in [
            ("standing", standing(10.0, 0.0), 3.0),
            ("walking", walking(10.0, 0.0), 3.0),
        ] {
            let (raw_bias, raw_rms) = floor_errors(&heights, truth, 0.577, floor_height);
            let (bias, rms) = floor_errors(&heights, truth, 0.577, capture_floor);
            eprintln!(
                "{name}: floor_height {raw_bias:+.3} cm (RMS {raw_rms:.3}), capture_floor {bias:+.3} (RMS {rms:.3})"
            );
            assert!(
                raw_bias < -0.4,
                "{name}: floor_height only {raw_bias} cm low"
            );
            assert!(
                bias.abs() < 0.6 * raw_bias.abs(),
                "{name}: {bias} cm against {raw_bias}"
            );
            assert!(
                rms < 0.65 * raw_rms,
                "{name}: RMS {rms} cm against {raw_rms}"
            );
        }
    }

    proptest! {
        #[test]
        fn the_floor_moves_and_scales_with_the_clip(
            shift in -200.0..200.0f64,
            scale in 0.2..5.0f64,
            seed in 0..1000u64,
        ) {
            let heights = with_noise(&walking(4.0, 1.0), 0.4, seed);
            let floor = capture_floor(&frames_of(&heights));
            let moved = capture_floor(&frames_of(&heights.clone().map(|h| {
                h.iter().map(|v| v + shift).collect()
            })));
            let scaled = capture_floor(&frames_of(&heights.map(|h| {
                h.iter().map(|v| v * scale).collect()
            })));
            prop_assert!((moved - floor - shift).abs() < 1e-9, "{moved} vs {floor} + {shift}");
            prop_assert!((scaled - floor * scale).abs() < 1e-9, "{scaled} vs {floor} x {scale}");
        }
    }
}
