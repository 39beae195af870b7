//! The baseline's answer that guides the network-guided pipeline and the refined baseline:
//! its pose (what the optimizer's pose term pulls towards), its path (the one the output's
//! root travels) and its feet (where the contact term and the planting hold them).

use mocap_dataset::Baseline;
use mocap_dataset::filter::low_pass;
use mocap_nn::Denoiser;
use mocap_skeleton::{Body, FeatureFrame, Positions, features, foot_contacts};

use crate::cleaned::cleaned_baseline;
use crate::config::{GuideChoice, RetargetConfig};
use crate::error::PipelineError;
use crate::steps::grown_contacts;

/// The guide of one clip on one body.
#[derive(Debug, Clone)]
pub(crate) struct Guide {
    pub(crate) positions: Vec<Positions>,
    pub(crate) features: Vec<FeatureFrame>,
    /// How much of it (0 to 1) is the baseline on the source as it is.
    pub(crate) raw_share: f64,
    /// How clean the source is (0 to 1, [`crate::NoiseRule::assess`]), whichever guide was
    /// chosen.
    pub(crate) clean_share: f64,
    /// The feet the optimizer and the planting hold ([`held_contacts`]): the source's, or the
    /// denoised baseline's where that is the guide.
    pub(crate) contacts: Vec<[bool; 4]>,
}

impl Guide {
    /// The guide of `baseline` on `body`; `cleaned` is its cleaned baseline
    /// ([`cleaned_baseline`] with the same `denoiser`) where the caller has made it already.
    pub(crate) fn new(
        baseline: &Baseline,
        body: &Body,
        config: &RetargetConfig,
        denoiser: Option<&Denoiser<f32>>,
        cleaned: Option<&Baseline>,
    ) -> Result<Guide, PipelineError> {
        let clean_share = config.noise.assess(baseline).clean_share;
        // For noise under 15 Hz, white or smoothed on the way, the denoised guide stood
        // nearer the clean motion than the filtered one.
        let noisy = config.guide.raw_share(clean_share) < 1.0;
        let denoised = denoiser.is_some() && noisy;
        let made;
        let cleaned = match cleaned {
            None if denoised => {
                made = cleaned_baseline(baseline, body, denoiser)?;
                Some(&made)
            }
            given => given,
        };
        let (positions, raw_share) =
            guide_positions(baseline, body, config.guide, clean_share, denoiser, cleaned)?;
        // A denoised guide holds the feet where the denoised baseline finds them: on the
        // noisy source, low-passed, they stood further from the clean motion (1 cm of
        // jitter, arms 0.8 / legs 1.3: the output 0.623 -> 0.588 cm from the clean baseline
        // on 13 CMU clips, 0.460 -> 0.446 on 30 Bandai validation clips, 0.633 -> 0.627 on 24
        // runs, at 3 to 10 % more skating, still under the filtered baseline's). The filtered
        // guide's own contacts did not help (CMU 0.691 -> 0.694, skating 3.82 -> 4.50).
        let contact_hz = config.output.contact_hz;
        let contacts = match cleaned {
            Some(cleaned) if denoised => held_contacts(cleaned, contact_hz),
            _ => held_contacts(baseline, contact_hz),
        };
        Ok(Guide {
            features: features(&positions),
            positions,
            contacts,
            raw_share,
            clean_share,
        })
    }
}

/// The guide's positions: with [`GuideChoice::Auto`], the baseline on the source as it is
/// where the source is clean, the baseline on the source cleaned where it is noisy, and a
/// blend between by `clean_share`: the same rule that decides how much of the Hips' fast
/// motion the output takes. A noisy guide put the noise back into the answer: with the
/// cleaned guide (an hour's model, 1 cm of jitter, 30 Bandai validation clips, three bodies)
/// the output stood 3.12, 2.91, 2.92 -> 2.75, 2.75, 2.68 cm from the clean baseline, all of it
/// from the root's path.
///
/// The cleaned baseline is `cleaned` where the caller has it already ([`cleaned_baseline`]
/// with the same `denoiser`), else made here. Returns the guide and how much of it (0 to 1) is
/// the baseline on the source as it is.
pub(crate) fn guide_positions(
    baseline: &Baseline,
    body: &Body,
    choice: GuideChoice,
    clean_share: f64,
    denoiser: Option<&Denoiser<f32>>,
    cleaned: Option<&Baseline>,
) -> Result<(Vec<Positions>, f64), PipelineError> {
    let raw = &baseline.retargeted.positions;
    let raw_share = choice.raw_share(clean_share);
    if raw_share >= 1.0 {
        return Ok((raw.clone(), 1.0));
    }
    let made;
    let filtered = match cleaned {
        Some(cleaned) => &cleaned.retargeted.positions,
        None => {
            made = cleaned_baseline(baseline, body, denoiser)?;
            &made.retargeted.positions
        }
    };
    let blend = raw
        .iter()
        .zip(filtered)
        .map(|(r, f)| std::array::from_fn(|j| f[j] + raw_share * (r[j] - f[j])))
        .collect();
    Ok((blend, raw_share))
}

/// The feet the optimizer and the planting hold: found on the source low-passed at
/// `contact_hz`, so that capture noise does not flicker them, then grown to the raw source's
/// ends of each contact; at 0, the source's own contacts.
pub(crate) fn held_contacts(baseline: &Baseline, contact_hz: f64) -> Vec<[bool; 4]> {
    if contact_hz == 0.0 {
        return baseline.contacts.clone();
    }
    let low_passed = foot_contacts(&low_pass(&baseline.normalized.positions, contact_hz, 60.0));
    grown_contacts(&low_passed, &baseline.contacts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_dataset::filter::EVAL_CUTOFF_HZ;
    use mocap_dataset::measures::mean_joint_distance;
    use mocap_dataset::{retarget_cleaned_onto, retarget_positions_onto};
    use mocap_skeleton::synthetic_walk;

    use crate::config::NoiseRule;
    use crate::jitter::jittered;

    #[test]
    fn a_noisy_source_is_guided_by_the_filtered_baseline_and_a_clean_one_by_its_own() {
        let rule = NoiseRule::default();
        let share = |b: &Baseline| rule.assess(b).clean_share;
        let body = Body::reference().scaled(&[0.8, 0.8, 1.3, 1.3, 1.0]);
        let walk = synthetic_walk(6.0);
        let clean = retarget_positions_onto(&walk, &body).unwrap();
        // Clean capture: the baseline's own answer, untouched.
        let (guide, raw) =
            guide_positions(&clean, &body, GuideChoice::Auto, share(&clean), None, None).unwrap();
        assert_eq!((guide, raw), (clean.retargeted.positions.clone(), 1.0));
        // 1 cm of capture noise: the baseline on the low-passed source, which stands nearer
        // the clean baseline than the noisy baseline does.
        for seed in [1, 2] {
            let jittered = jittered(&walk, 1.0, 0.0, seed);
            let noisy = retarget_positions_onto(&jittered, &body).unwrap();
            let auto = GuideChoice::Auto;
            let (guide, raw) =
                guide_positions(&noisy, &body, auto, share(&noisy), None, None).unwrap();
            let filtered = GuideChoice::Filtered;
            let filtered =
                guide_positions(&noisy, &body, filtered, share(&noisy), None, None).unwrap();
            assert_eq!((&guide, raw), (&filtered.0, 0.0));
            // It is `eval`'s filtered baseline, the source itself low-passed and grounded on
            // the noisy source's floor: the same positions to the last bit.
            let eval_filtered = retarget_cleaned_onto(
                &low_pass(&jittered, EVAL_CUTOFF_HZ, 60.0),
                noisy.normalized.grounding(),
                &body,
            )
            .unwrap();
            assert_eq!(guide, eval_filtered.retargeted.positions);
            let (guided, copied) = (
                mean_joint_distance(&guide, &clean.retargeted.positions),
                mean_joint_distance(&noisy.retargeted.positions, &clean.retargeted.positions),
            );
            // Measured: 0.67-0.75 against 1.18-1.36 cm.
            assert!(
                guided < 0.7 * copied && guided < 0.8,
                "seed {seed}: {guided} vs {copied} cm"
            );
            // `raw` keeps the noise.
            let raw = guide_positions(&noisy, &body, GuideChoice::Raw, share(&noisy), None, None)
                .unwrap();
            assert_eq!(raw, (noisy.retargeted.positions.clone(), 1.0));
        }
    }

    #[test]
    fn contacts_at_no_cutoff_are_the_sources_own() {
        let body = Body::reference().scaled(&[0.8, 0.8, 1.3, 1.3, 1.0]);
        let noisy = jittered(&synthetic_walk(4.0), 1.0, 0.0, 3);
        let baseline = retarget_positions_onto(&noisy, &body).unwrap();
        assert_eq!(held_contacts(&baseline, 0.0), baseline.contacts);
        // The low-passed contacts flicker less than the noisy source's: fewer runs of contact.
        let runs = |flags: &[[bool; 4]]| {
            (0..4)
                .map(|p| flags.windows(2).filter(|w| w[1][p] && !w[0][p]).count())
                .sum::<usize>()
        };
        let held = held_contacts(&baseline, 10.0);
        assert!(
            runs(&held) < runs(&baseline.contacts),
            "{} runs held, {} raw",
            runs(&held),
            runs(&baseline.contacts)
        );
    }
}
