//! The prediction phase: the network and the kinematic optimizer over a clip's normalized
//! features, then the steps to the target body ([`crate::OutputConfig`]); and the same steps
//! with the network left out (the refined baseline, `guide-only`).

use std::sync::atomic::{AtomicUsize, Ordering};

use mocap_dataset::{Baseline, leg_ik, plant_feet_rolling_at};
use mocap_ik::{IkReport, fit_body, fitting_ik};
use mocap_latent_opt::{ClipResult, Inputs, retarget_clip, window_starts};
use mocap_nn::Denoiser;
use mocap_skeleton::{
    Body, FeatureFrame, JOINT_COUNT, Motion, Positions, body_positions, features, joint,
};

use serde::Serialize;

use crate::config::{RetargetConfig, RootPath};
use crate::error::PipelineError;
use crate::guide::Guide;
use crate::model::TrainedModel;
use crate::steps::{joints_low_passed, place, with_path_of, with_posture_of};

/// How far a long step has come: `done` of `total` units (the optimizer's windows).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Units finished.
    pub done: usize,
    /// Units in all.
    pub total: usize,
}

/// The network's retargeting of one clip, with what each stage made.
#[derive(Debug)]
pub struct Prediction {
    /// The target body's motion (its skeleton, 60 fps), fitted to the optimized positions.
    pub motion: Motion,
    /// Its canonical joint positions.
    pub positions: Vec<Positions>,
    /// The network's first answer, as positions placed like the result (not fitted).
    pub first_positions: Vec<Positions>,
    /// The optimized features (low-passed by `smooth_hz`; their own posture, not yet the
    /// guide's), placed as world positions where the output's root goes (before the IK fit).
    pub optimized_positions: Vec<Positions>,
    /// The optimizer's windows.
    pub windows: ClipResult,
    /// The IK fit of every frame.
    pub fit: Vec<IkReport>,
    /// The baseline's answer that guided it, and the feet it held: what
    /// [`Prediction::guide_only`] runs the same steps on.
    guide: Guide,
}

/// The optimizer's work over a clip's windows: each objective term a window's mean, before
/// and after.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptimizerSummary {
    /// Windows optimized.
    pub windows: usize,
    /// Iterations over all windows.
    pub iterations: u64,
    /// Decoder passes over all windows.
    pub decoder_passes: u64,
    /// The weighted objective at the network's answer.
    pub objective_before: f64,
    /// The weighted objective after the optimizer.
    pub objective_after: f64,
    /// The bone-length term before (cm²).
    pub bone_term_before_cm2: f64,
    /// The bone-length term after (cm²).
    pub bone_term_after_cm2: f64,
    /// The contact term before (cm²).
    pub contact_term_before_cm2: f64,
    /// The contact term after (cm²).
    pub contact_term_after_cm2: f64,
    /// The trajectory term before.
    pub trajectory_term_before: f64,
    /// The trajectory term after.
    pub trajectory_term_after: f64,
    /// The pose term before (cm²).
    pub pose_term_before_cm2: f64,
    /// The pose term after (cm²).
    pub pose_term_after_cm2: f64,
    /// Why each window's optimizer stopped.
    pub stopped: Vec<String>,
    /// The IK fit's worst point over the clip (cm).
    pub ik_fit_worst_cm: f64,
    /// Seconds a window took.
    pub seconds_per_window: f64,
}

impl Prediction {
    /// What the optimizer did over the clip.
    pub fn optimizer_summary(&self) -> OptimizerSummary {
        let reports = &self.windows.reports;
        let mean = |f: fn(&mocap_latent_opt::Report) -> f64| {
            reports.iter().map(f).sum::<f64>() / reports.len() as f64
        };
        OptimizerSummary {
            windows: reports.len(),
            iterations: reports.iter().map(|r| r.iterations).sum(),
            decoder_passes: reports.iter().map(|r| r.decoder_passes).sum(),
            objective_before: mean(|r| r.before.total),
            objective_after: mean(|r| r.after.total),
            bone_term_before_cm2: mean(|r| r.before.bones),
            bone_term_after_cm2: mean(|r| r.after.bones),
            contact_term_before_cm2: mean(|r| r.before.contacts),
            contact_term_after_cm2: mean(|r| r.after.contacts),
            trajectory_term_before: mean(|r| r.before.trajectory),
            trajectory_term_after: mean(|r| r.after.trajectory),
            pose_term_before_cm2: mean(|r| r.before.pose),
            pose_term_after_cm2: mean(|r| r.after.pose),
            stopped: reports.iter().map(|r| r.stopped.clone()).collect(),
            ik_fit_worst_cm: self.fit.iter().map(|r| r.max_error).fold(0.0, f64::max),
            seconds_per_window: mean(|r| r.seconds),
        }
    }

    /// The output's steps with the network left out, on this result's guide and contacts:
    /// the guide placed on its own path, fitted and planted as the output is. What the network
    /// adds to the output is the difference between the two (`eval`'s `guide-only` row).
    pub fn guide_only(&self, body: &Body, config: &RetargetConfig) -> Vec<Positions> {
        body_positions(&guide_refitted(&self.guide, body, config, 0.0))
    }

    /// [`refined_baseline`] on this result's guide and contacts: the same positions, without
    /// building the guide again (for a noisy source, a second retarget of the cleaned clip).
    pub fn refined(&self, body: &Body, config: &RetargetConfig) -> Vec<Positions> {
        body_positions(&guide_refitted(&self.guide, body, config, config.refine_hz))
    }
}

/// Runs the network and the optimizer over the normalized clip of `baseline` and the steps
/// after them, as `config` says ([`crate::Method::NetworkGuided`], or with
/// [`RetargetConfig::paper`] the paper's prediction). `denoiser` cleans a noisy source's guide;
/// `cleaned` is the baseline's [`crate::cleaned_baseline`] with that denoiser where the caller
/// has made it already (`eval` measures it), so that it is not made again. `progress` hears
/// of every window the optimizer finishes.
pub fn predict(
    trained: &TrainedModel,
    baseline: &Baseline,
    body: &Body,
    config: &RetargetConfig,
    denoiser: Option<&Denoiser<f32>>,
    cleaned: Option<&Baseline>,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Prediction, PipelineError> {
    config.check()?;
    // The network knows a body by its five ratios; the fit after it gives every bone the
    // body's own length.
    let ratios = &body.ratios_to(&Body::reference());
    let source = features(&baseline.normalized.positions);
    let window = trained.model.config.frames;
    let total = window_starts(source.len().max(window), window).len();
    progress(Progress { done: 0, total });
    let done = AtomicUsize::new(0);
    let tick = || {
        let done = done.fetch_add(1, Ordering::Relaxed) + 1;
        progress(Progress { done, total });
    };
    // The baseline's answer guides the optimizer (its pose for the pose term, its path for
    // the feet) and gives the output its path and slow posture.
    let guide = Guide::new(baseline, body, config, denoiser, cleaned)?;
    let mut result = retarget_clip(
        &trained.model,
        &trained.stats,
        Inputs::new(&source, &guide.contacts).with_guide(&guide.features),
        ratios,
        &config.optimize_options(guide.raw_share),
        &tick,
    )?;
    let steps = &config.output;
    if steps.smooth_hz > 0.0 {
        result.optimized = joints_low_passed(&result.optimized, steps.smooth_hz);
    }
    let posture_hz = steps.posture_hz_for(guide.raw_share);
    let posed = if posture_hz > 0.0 {
        with_posture_of(&result.optimized, &guide.features, posture_hz)
    } else {
        result.optimized.clone()
    };
    let (motion, fit) = fitted_and_planted(&posed, &guide, body, config);
    Ok(Prediction {
        positions: body_positions(&motion),
        motion,
        first_positions: place(&result.first, &guide.positions),
        optimized_positions: placed_on_path(&result.optimized, &guide, config),
        windows: result,
        fit,
        guide,
    })
}

/// The baseline refined by the network-guided pipeline's steps with no network
/// ([`crate::Method::RefinedBaseline`]): its answer (the cleaned baseline's on a noisy source,
/// as [`RetargetConfig::guide`] decides), each joint's place about the reference point
/// low-passed at [`RetargetConfig::refine_hz`], placed on its own path (whole on a clean
/// source), the body fitted and the feet planted again as the network's output's are.
///
/// Measured at 12 Hz on clips never trained on (arms 0.8 / legs 1.3; Bandai validation /
/// Bandai runs / CMU): 0.18 / 0.25 / 0.28 cm from the baseline's joints, skating 1.70 / 5.29
/// / 3.14 cm/s against the baseline's 2.52 / 8.02 / 4.70, jerk 29 / 84 / 49 k cm/s³ against
/// 59 / 238 / 80, the path within 0.001 cm a frame of the source's. The baseline on the source
/// low-passed at 12 Hz instead is smoother still, but its feet skate more than the
/// baseline's and its path strays.
pub fn refined_baseline(
    baseline: &Baseline,
    body: &Body,
    config: &RetargetConfig,
    denoiser: Option<&Denoiser<f32>>,
    cleaned: Option<&Baseline>,
) -> Result<Motion, PipelineError> {
    config.check()?;
    let guide = Guide::new(baseline, body, config, denoiser, cleaned)?;
    Ok(guide_refitted(&guide, body, config, config.refine_hz))
}

/// The guide's own answer through the output's steps ([`fitted_and_planted`]), each joint's
/// place about the reference point low-passed at `smooth_hz` first (0: as it is).
fn guide_refitted(guide: &Guide, body: &Body, config: &RetargetConfig, smooth_hz: f64) -> Motion {
    let smoothed;
    let frames = if smooth_hz > 0.0 {
        smoothed = joints_low_passed(&guide.features, smooth_hz);
        &smoothed
    } else {
        &guide.features
    };
    fitted_and_planted(frames, guide, body, config).0
}

/// The steps after the network and the optimizer, shared by the output and the guide-only
/// answer: `frames` placed on the guide's path (with [`RootPath::Baseline`]), the body fitted
/// to them, the feet planted (unless `plant_feet` is off) with the guide's contacts. Returns
/// the motion and the fit's reports.
fn fitted_and_planted(
    frames: &[FeatureFrame],
    guide: &Guide,
    body: &Body,
    config: &RetargetConfig,
) -> (Motion, Vec<IkReport>) {
    let steps = &config.output;
    let placed = placed_on_path(frames, guide, config);
    let mut weights = [1.0; JOINT_COUNT];
    if steps.root == RootPath::Baseline {
        weights[joint::HIPS] = steps.hips_fit_weight;
    }
    let (mut motion, fit) = fit_body(body, &placed, &weights, fitting_ik());
    if steps.plant_feet {
        motion = plant_feet_rolling_at(
            body.clone(),
            &body.ratios_to(&Body::reference()),
            motion,
            &guide.contacts,
            leg_ik(),
            steps.roll_follow_hz(guide.raw_share),
        )
        .motion;
    }
    (motion, fit)
}

/// `frames` as world positions where the guide starts, on the guide's path with
/// [`RootPath::Baseline`], on their own with [`RootPath::Network`].
fn placed_on_path(
    frames: &[FeatureFrame],
    guide: &Guide,
    config: &RetargetConfig,
) -> Vec<Positions> {
    match config.output.root {
        RootPath::Baseline => place(
            &with_path_of(
                frames,
                &guide.features,
                guide.clean_share,
                config.output.hips_path_hz,
            ),
            &guide.positions,
        ),
        RootPath::Network => place(frames, &guide.positions),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_dataset::measures::{MeasureContext, measure, root_velocity};
    use mocap_dataset::retarget_positions_onto;
    use mocap_skeleton::synthetic_walk;

    #[test]
    fn guide_only_is_the_baseline_refitted_and_planted_on_its_own_path() {
        let body = Body::reference().scaled(&[0.8, 0.8, 1.3, 1.3, 1.0]);
        let baseline = retarget_positions_onto(&synthetic_walk(4.0), &body).unwrap();
        let config = RetargetConfig::default();
        let guide = Guide::new(&baseline, &body, &config, None, None).unwrap();
        let positions = body_positions(&guide_refitted(&guide, &body, &config, 0.0));
        let velocity = root_velocity(&baseline.normalized.positions, 1.3);
        let context = MeasureContext {
            body: &body,
            contacts: &baseline.contacts,
            root_velocity: &velocity,
            fps: 60.0,
        };
        let own = measure(&positions, &context, Some(&baseline.retargeted.positions));
        let reference = measure(&baseline.retargeted.positions, &context, None);
        // Every bone the body's, the path the baseline's, the joints where the baseline's are
        // but for the planting's own differences, the feet no less still. Measured: bones
        // 1e-12 %, the path 3e-6 cm a frame, 0.004 cm from the baseline's joints, skating
        // 0.0001 cm/s against the baseline's 0.13 (its feet planted again, with the output's
        // contacts and roll).
        assert!(own.bone_error_max_percent < 1e-6, "{own:?}");
        assert!(own.trajectory_error_cm_per_frame < 1e-4, "{own:?}");
        assert!(own.position_error_cm.unwrap() < 0.05, "{own:?}");
        assert!(
            own.foot_skating_cm_per_s <= reference.foot_skating_cm_per_s,
            "{own:?} against {reference:?}"
        );
    }

    #[test]
    fn held_feet_roll_slowly_only_where_the_output_keeps_the_networks_posture() {
        let same = |a: f64, b: f64| assert!((a - b).abs() < 1e-12, "{a} Hz, not {b}");
        let with_posture = |clean: f64, noisy: f64| {
            let mut config = RetargetConfig::default();
            config.output.posture_hz = clean;
            config.output.noisy_posture_hz = noisy;
            config.output
        };
        let defaults = RetargetConfig::default().output;
        let (network, guided) = (
            defaults.network_roll_follow_hz,
            defaults.guide_roll_follow_hz,
        );
        // The defaults: the guide's posture on both sides, so the guide's roll whatever the
        // source's noise.
        for share in [0.0, 0.3, 1.0] {
            same(defaults.roll_follow_hz(share), guided);
        }
        // The network's posture above 2 Hz on a clean source: the network's slow roll there,
        // the guide's on a noisy one, blended between.
        let apart = with_posture(2.0, defaults.noisy_posture_hz);
        same(apart.roll_follow_hz(1.0), network);
        same(apart.roll_follow_hz(0.0), guided);
        same(apart.roll_follow_hz(0.5), 0.5 * (network + guided));
        // 0 is the network's whole posture; the threshold itself is the guide's.
        same(with_posture(12.0, 0.0).roll_follow_hz(0.0), network);
        let at = defaults.guide_feet_posture_hz;
        same(with_posture(at, 12.0).roll_follow_hz(1.0), guided);
    }

    #[test]
    fn the_posture_cutoff_is_the_clean_guides_or_the_filtered_ones_and_blends_between() {
        let same = |a: f64, b: f64| assert!((a - b).abs() < 1e-12, "{a} Hz, not {b}");
        let defaults = RetargetConfig::default().output;
        same(defaults.posture_hz_for(1.0), defaults.posture_hz);
        same(defaults.posture_hz_for(0.0), defaults.noisy_posture_hz);
        let mut apart = defaults.clone();
        (apart.posture_hz, apart.noisy_posture_hz) = (2.0, 12.0);
        same(apart.posture_hz_for(1.0), 2.0);
        same(apart.posture_hz_for(0.0), 12.0);
        same(apart.posture_hz_for(0.25), 9.5);
        // 0 is the network's own posture where that side's guide is: a clean source and
        // between (a noisy one keeps the noisy cutoff), and back.
        let mut own = defaults.clone();
        own.posture_hz = 0.0;
        same(own.posture_hz_for(1.0), 0.0);
        same(own.posture_hz_for(0.5), 0.0);
        same(own.posture_hz_for(0.0), defaults.noisy_posture_hz);
        let mut own_noisy = defaults.clone();
        own_noisy.noisy_posture_hz = 0.0;
        same(own_noisy.posture_hz_for(0.0), 0.0);
        same(own_noisy.posture_hz_for(1.0), defaults.posture_hz);
    }
}
