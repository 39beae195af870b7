//! One clip through a named method: the entry point a program calls.

use mocap_dataset::filter::low_pass;
use mocap_dataset::{
    Baseline, FootSummary, Grounding, NORMALIZE_WEIGHTS, copy_onto, floor_and_scale, name_hash,
    retarget_baseline_onto, retarget_cleaned_onto, retarget_positions_onto,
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

/// How the written output's feet held, against a plain scaled copy's.
#[derive(Debug, Clone)]
pub struct FeetReport {
    /// The output's contact steps (and, for the baseline methods, how far its hips were
    /// lowered for a leg to reach).
    pub feet: FootSummary,
    /// A plain scaled copy's (the normalized rotations on the body, no IK).
    pub copied: FootSummary,
    /// Whether the output is the baseline's planted motion itself (whose hips were lowered to
    /// reach), not a motion fitted anew.
    pub planted_baseline: bool,
}

impl Retargeted {
    /// How the feet of `written` (the output's canonical points as written, on a rig its
    /// mapped points; 60 fps) held where the source has them in contact, against a plain
    /// scaled copy on `body`; `source` is the baseline the run was given.
    pub fn feet(
        &self,
        method: Method,
        written: &[Positions],
        source: &Baseline,
        body: &Body,
    ) -> FeetReport {
        let baseline = self.baseline.as_ref().unwrap_or(source);
        let mut feet = FootSummary::measure(written, &baseline.contacts);
        let planted_baseline = matches!(method, Method::Baseline | Method::DenoisedBaseline);
        if planted_baseline {
            feet.add_sinks(&baseline.retargeted.hip_sinks);
        }
        let copy = copy_onto(&baseline.normalized.motion, &Body::reference(), body);
        FeetReport {
            feet,
            copied: FootSummary::measure(&body_positions(&copy), &baseline.contacts),
            planted_baseline,
        }
    }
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
        let made = |motion: Motion, positions: Vec<Positions>| Retargeted {
            motion,
            positions,
            baseline: None,
            prediction: None,
            denoised: None,
        };
        Ok(match config.method {
            Method::Baseline => made(
                baseline.retargeted.motion.clone(),
                baseline.retargeted.positions.clone(),
            ),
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
                let positions = body_positions(&motion);
                made(motion, positions)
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

impl RetargetConfig {
    /// One line on what a run with this configuration does to its clip: the method, the
    /// network file and the optimizer where it runs one (`model`), what was done to the
    /// source first.
    pub fn describe_run(&self, model: Option<&std::path::Path>, source: &SourceOptions) -> String {
        let method = self.method;
        let mut line = match model.filter(|_| method.needs_model()) {
            Some(path) => format!(
                "{method}: {}; network {} ({} iterations per window, {:?})",
                method.describe(),
                path.display(),
                self.optimizer.iterations,
                self.optimizer.solver
            ),
            None if method == Method::RefinedBaseline => {
                format!("{method}: {} (at {} Hz)", method.describe(), self.refine_hz)
            }
            None => format!("{method}: {}", method.describe()),
        };
        if source.jitter_cm > 0.0 {
            line += &format!(
                ", on the source jittered by {} cm RMS (seed {}; capture noise added)",
                source.jitter_cm, source.seed
            );
        }
        if source.low_pass_hz > 0.0 {
            line += &format!(", the source low-passed at {} Hz", source.low_pass_hz);
        }
        line
    }
}
