//! One clip through a named method: the entry point a program calls.

use mocap_dataset::filter::low_pass;
use mocap_dataset::{
    Baseline, Grounding, NORMALIZE_WEIGHTS, floor_and_scale, name_hash, retarget_baseline_onto,
    retarget_cleaned_onto, retarget_positions_onto,
};
use mocap_nn::Denoiser;
use mocap_skeleton::{Body, MappedClip, Motion, Positions, body_positions};

use crate::cleaned::{DenoiseReport, denoised_baseline};
use crate::config::{Method, RetargetConfig};
use crate::error::PipelineError;
use crate::jitter::jittered;
use crate::model::TrainedModel;
use crate::predict::{Prediction, Progress, predict, refined_baseline};

/// What is done to the source before any method sees it: capture noise added to measure a
/// method against it, and a low-pass (the standard answer to noisy capture). Both off by
/// default.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SourceOptions {
    /// Gaussian noise of this RMS size (cm) on every joint position at 60 fps ([`jittered`]).
    pub jitter_cm: f64,
    /// The noise low-passed at this many Hz and scaled back to the same size; 0 leaves it
    /// white.
    pub jitter_hz: f64,
    /// The noise's seed, mixed with the clip's name (each clip its own noise).
    pub seed: u64,
    /// Low-pass the source (after the jitter) at this many Hz: a 2nd-order Butterworth run
    /// forward and back; 0 leaves it as it is.
    pub low_pass_hz: f64,
}

/// The baseline of `clip` on `body`, after `options`. `name` seeds the jitter (the path as
/// the user gave it, so that the same path gives the same noise).
pub fn source_baseline(
    clip: &MappedClip,
    name: &str,
    body: &Body,
    options: &SourceOptions,
) -> Result<Baseline, PipelineError> {
    if options.jitter_cm == 0.0 && options.low_pass_hz == 0.0 {
        return Ok(retarget_baseline_onto(&clip.motion, &clip.map, body)?);
    }
    let mut positions = clip.positions_60fps();
    if options.jitter_cm > 0.0 {
        let seed = options.seed ^ name_hash(name);
        positions = jittered(&positions, options.jitter_cm, options.jitter_hz, seed);
    }
    if options.low_pass_hz == 0.0 {
        return Ok(retarget_positions_onto(&positions, body)?);
    }
    // Put on the reference body as the source before the low-pass is, as `eval`'s filtered
    // row is.
    let (floor, alpha) = floor_and_scale(&positions, &Body::reference(), &NORMALIZE_WEIGHTS)?;
    let low_passed = low_pass(&positions, options.low_pass_hz, 60.0);
    Ok(retarget_cleaned_onto(
        &low_passed,
        Grounding { floor, alpha },
        body,
    )?)
}

/// A retargeting run: the configuration and what the methods may need besides a clip.
#[derive(Debug, Clone)]
pub struct Retargeter<'a> {
    /// The method and its values.
    pub config: RetargetConfig,
    /// The trained network ([`Method::Paper`], [`Method::NetworkGuided`]).
    pub model: Option<&'a TrainedModel>,
    /// The learned denoiser: what [`Method::DenoisedBaseline`] cleans the source with, and
    /// what cleans a noisy source's guide in the guided methods.
    pub denoiser: Option<&'a Denoiser<f32>>,
}

/// One clip retargeted.
#[derive(Debug)]
pub struct Retargeted {
    /// The target body's motion at 60 fps.
    pub motion: Motion,
    /// Its canonical joint positions (cm).
    pub positions: Vec<Positions>,
    /// The baseline whose contacts and normalization the output stands on: the given one,
    /// or with [`Method::DenoisedBaseline`] the one on the denoised source.
    pub baseline: Option<Baseline>,
    /// With a model: every stage of the network's answer.
    pub prediction: Option<Prediction>,
    /// With [`Method::DenoisedBaseline`]: what the denoiser did.
    pub denoised: Option<DenoiseReport>,
}

impl Retargeter<'_> {
    /// Checks that the configuration is usable and that the method has what it needs.
    pub fn check(&self) -> Result<(), PipelineError> {
        self.config.check()?;
        let method = self.config.method;
        if method.needs_model() && self.model.is_none() {
            return Err(PipelineError::NoModel(method.name()));
        }
        if method == Method::DenoisedBaseline && self.denoiser.is_none() {
            return Err(PipelineError::NoDenoiser(method.name()));
        }
        Ok(())
    }

    /// Retargets the clip whose baseline on `body` is `baseline` ([`source_baseline`]) by the
    /// configured method. `progress` hears of the optimizer's windows.
    pub fn retarget(
        &self,
        baseline: &Baseline,
        body: &Body,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<Retargeted, PipelineError> {
        self.check()?;
        let config = &self.config;
        let denoiser = self.denoiser;
        let made = |motion: &Motion, positions: &[Positions]| Retargeted {
            motion: motion.clone(),
            positions: positions.to_vec(),
            baseline: None,
            prediction: None,
            denoised: None,
        };
        Ok(match config.method {
            Method::Baseline => made(&baseline.retargeted.motion, &baseline.retargeted.positions),
            Method::DenoisedBaseline => {
                let denoiser = denoiser.ok_or(PipelineError::NoDenoiser("denoised-baseline"))?;
                let (cleaned, report) = denoised_baseline(baseline, body, denoiser)?;
                Retargeted {
                    motion: cleaned.retargeted.motion.clone(),
                    positions: cleaned.retargeted.positions.clone(),
                    baseline: Some(cleaned),
                    prediction: None,
                    denoised: Some(report),
                }
            }
            Method::RefinedBaseline => {
                let motion = refined_baseline(baseline, body, config, denoiser, None)?;
                made(&motion, &body_positions(&motion))
            }
            method @ (Method::Paper | Method::NetworkGuided) => {
                let model = self.model.ok_or(PipelineError::NoModel(method.name()))?;
                let prediction = predict(model, baseline, body, config, denoiser, None, progress)?;
                Retargeted {
                    motion: prediction.motion.clone(),
                    positions: prediction.positions.clone(),
                    baseline: None,
                    prediction: Some(prediction),
                    denoised: None,
                }
            }
        })
    }
}
