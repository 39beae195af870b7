//! How clean a source is: the one noise rule that `inspect`, `retarget` and `eval` share.
//!
//! Read on the Hips of the source as normalized onto the reference body, so that it is a
//! property of the capture, the same whatever body the clip goes to (measured on the target
//! body, the root's scaling by the legs' ratio scaled the noise with it). Two estimates: the
//! white noise ([`white_noise_deviation`]) and the Hips' motion in a band where noise smoothed
//! on the way shows; the lower of the two cleanness shares decides.

use mocap_dataset::Baseline;
use mocap_dataset::filter::{low_pass_signal, white_noise_deviation};
use mocap_skeleton::{FeatureFrame, features, joint};
use serde::Serialize;

use crate::config::NoiseRule;

/// What [`NoiseRule::assess`] read on a source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SourceNoise {
    /// White noise on the normalized source's Hips across the floor (cm, x and z pooled).
    pub white_cm: f64,
    /// RMS of the Hips' motion across the floor in [`NoiseRule::band_hz`] (cm).
    pub band_cm: f64,
    /// How clean the source is, 0 (noisy) to 1 (clean): the lower of the two estimates'
    /// shares.
    pub clean_share: f64,
}

impl SourceNoise {
    /// Whether the source carries more noise than clean capture does: what makes the
    /// network-guided pipeline and the refined baseline take a cleaned guide.
    pub fn is_noisy(&self) -> bool {
        self.clean_share < 1.0
    }
}

impl NoiseRule {
    /// Reads the noise on the normalized source of `baseline`.
    pub fn assess(&self, baseline: &Baseline) -> SourceNoise {
        let frames = features(&baseline.normalized.positions);
        let white_cm = hips_noise(&frames);
        let band_cm = self.hips_band(&frames);
        SourceNoise {
            white_cm,
            band_cm,
            clean_share: self
                .white_share(white_cm)
                .min(share_between(band_cm, self.band_noise_cm)),
        }
    }

    /// How much (0 to 1) of the path's fastest Hips motion across the floor the output takes,
    /// given the white noise on them (cm): all of it under the rule's first value, none over
    /// its second, linearly between.
    pub(crate) fn white_share(&self, noise: f64) -> f64 {
        share_between(noise, self.white_noise_cm)
    }

    /// The RMS (cm, x and z pooled) of the Hips' motion across the floor between the band's
    /// two cutoffs, a sixth of a second at each end left out (where the filters start from a
    /// standstill).
    fn hips_band(&self, frames: &[FeatureFrame]) -> f64 {
        let hips = 3 * (1 + joint::HIPS);
        let edge = 10;
        if frames.len() <= 2 * edge {
            return 0.0;
        }
        let band = |axis: usize| -> f64 {
            let signal: Vec<f64> = frames.iter().map(|f| f[hips + axis]).collect();
            let [low, high] = self.band_hz.map(|hz| low_pass_signal(&signal, hz, 60.0));
            let middle = edge..signal.len() - edge;
            let power: f64 = middle.clone().map(|t| (high[t] - low[t]).powi(2)).sum();
            power / middle.len() as f64
        };
        (0.5 * (band(0) + band(2))).sqrt()
    }
}

/// 1 under `clean`, 0 over `noisy`, linearly between.
fn share_between(value: f64, [clean, noisy]: [f64; 2]) -> f64 {
    ((noisy - value) / (noisy - clean)).clamp(0.0, 1.0)
}

/// The white noise (cm, [`white_noise_deviation`]) on the Hips of `frames` across the floor,
/// x and z pooled.
pub(crate) fn hips_noise(frames: &[FeatureFrame]) -> f64 {
    let hips = 3 * (1 + joint::HIPS);
    let deviation = |axis: usize| {
        let signal: Vec<f64> = frames.iter().map(|f| f[hips + axis]).collect();
        white_noise_deviation(&signal, 60.0)
    };
    (0.5 * (deviation(0).powi(2) + deviation(2).powi(2))).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_dataset::retarget_positions_onto;
    use mocap_skeleton::{Body, synthetic_walk};

    use crate::jitter::jittered;

    #[test]
    fn noise_smoothed_on_the_way_is_told_from_clean_capture_and_from_white_noise() {
        let rule = NoiseRule::default();
        let body = Body::reference().scaled(&[0.8, 0.8, 1.3, 1.3, 1.0]);
        let walk = synthetic_walk(8.0);
        let clean = rule.assess(&retarget_positions_onto(&walk, &body).unwrap());
        assert!(clean.band_cm < rule.band_noise_cm[0] / 3.0);
        assert_eq!(clean.clean_share.to_bits(), 1f64.to_bits());
        assert!(!clean.is_noisy());
        for seed in [1, 2] {
            // White: both estimates see it.
            let white = retarget_positions_onto(&jittered(&walk, 1.0, 0.0, seed), &body).unwrap();
            let white = rule.assess(&white);
            assert_eq!(white.clean_share.to_bits(), 0f64.to_bits());
            assert!(white.band_cm > rule.band_noise_cm[1], "seed {seed}");
            // Low-passed at 15 Hz: the white estimate reads under its noisy threshold, the
            // band over its own.
            let smooth = retarget_positions_onto(&jittered(&walk, 1.0, 15.0, seed), &body).unwrap();
            let smooth = rule.assess(&smooth);
            assert!(
                smooth.white_cm < rule.white_noise_cm[1],
                "seed {seed}: {} cm",
                smooth.white_cm
            );
            assert!(smooth.band_cm > rule.band_noise_cm[1], "seed {seed}");
            assert_eq!(smooth.clean_share.to_bits(), 0f64.to_bits());
            assert!(smooth.is_noisy());
        }
    }

    #[test]
    fn whether_a_source_is_noisy_does_not_hang_on_the_body_it_goes_to() {
        // The synthetic walk, clean and with 0.1 and 0.3 cm of jitter, onto long legs, short
        // legs and a long spine: one noise figure for all three (read on the target body, it
        // would go with the legs' ratio: 1.625 times on legs 1.3 what it is on legs 0.8), and
        // clean is clean, 0.3 cm noisy.
        let rule = NoiseRule::default();
        let walk = synthetic_walk(6.0);
        let bodies = [
            [0.8, 0.8, 1.3, 1.3, 1.0],
            [1.3, 1.3, 0.8, 0.8, 1.0],
            [1.0, 1.0, 1.0, 1.0, 1.5],
        ];
        for (cm, share) in [(0.0, Some(1.0)), (0.1, None), (0.3, Some(0.0))] {
            let source = jittered(&walk, cm, 0.0, 7);
            let read: Vec<SourceNoise> = bodies
                .iter()
                .map(|ratios| {
                    let body = Body::reference().scaled(ratios);
                    rule.assess(&retarget_positions_onto(&source, &body).unwrap())
                })
                .collect();
            assert!(
                read.iter()
                    .all(|n| (n.white_cm - read[0].white_cm).abs() < 1e-9),
                "{cm} cm of jitter: {read:?}"
            );
            if let Some(share) = share {
                for noise in &read {
                    assert!(
                        (noise.clean_share - share).abs() < 1e-12,
                        "{cm} cm: {read:?}"
                    );
                }
            }
        }
    }
}
