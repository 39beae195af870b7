//! `eval`'s measuring: every method on a clip, by the measures of SPEC.md, each against the
//! baseline on the same source and, where the source was corrupted, against the clean
//! source's baseline too.

use mocap_dataset::filter::EVAL_CUTOFF_HZ;
use mocap_dataset::measures::{
    MeasureContext, Measures, mean_joint_distance, measure, root_velocity,
};
use mocap_dataset::{Baseline, copy_onto, name_hash, retarget_positions_onto};
use mocap_nn::Denoiser;
use mocap_skeleton::{Body, MappedClip, Positions, Ratios, body_positions};

use crate::cleaned::{cleaned_baseline, filtered_baseline};
use crate::config::RetargetConfig;
use crate::error::PipelineError;
use crate::jitter::jittered;
use crate::model::TrainedModel;
use crate::predict::{Prediction, predict, refined_baseline};

/// The methods compared, in the order of the table (`filtered` with `--jitter` only,
/// `denoised` with `--denoiser` only, the network's five with a model only).
pub const ROWS: [(&str, &str); 10] = [
    (
        "copy",
        "plain scaled copy: the normalized rotations on the body, the root scaled by the legs, no IK (each figure's reference)",
    ),
    (
        "baseline",
        "IK baseline: normalized rotations copied, legs by IK (its output)",
    ),
    (
        "filtered",
        "IK baseline on the source low-passed first (2nd-order Butterworth run forward and back, --filter-hz, 6 Hz by default): the standard answer to noisy capture",
    ),
    (
        "denoised",
        "IK baseline on the normalized source cleaned by the learned denoiser first (--denoiser; `train-denoiser`): the filter's place in the pipeline, learned",
    ),
    (
        "paper",
        "the paper's prediction (`--method paper`): network + kinematic optimizer on the network's own path, the body fitted by IK, nothing after",
    ),
    (
        "network",
        "the network's first answer, positions rebuilt from its features",
    ),
    (
        "network+opt",
        "after the kinematic optimizer, positions rebuilt from its features (low-passed by output.smooth_hz, on the output's path; its own posture)",
    ),
    (
        "output",
        "network + optimizer, its slow posture (under output.posture_hz) the guide's, the target body fitted by IK, its feet planted, its root on the guide's path; the guide is the baseline, on a noisy source the filtered baseline (the denoised one with --denoiser): what `retarget --method network-guided` writes",
    ),
    (
        "guide-only",
        "the output's steps with the network left out: its guide placed, fitted and planted as the output is; what the network adds is the difference from `output`",
    ),
    (
        "refined",
        "the baseline refined by the output's steps with no network (the config's refine_hz): its joints low-passed about its path, the body fitted, the feet planted again; on a noisy source the filtered (or with --denoiser the denoised) baseline refined: what `retarget --method refined-baseline` writes",
    ),
];

/// One clip's measures, a row per method.
#[derive(Debug)]
pub struct ClipEval {
    /// The clip, as the caller named it.
    pub name: String,
    /// The measures of each row of [`ROWS`] present, in that order.
    pub rows: Vec<(&'static str, Measures)>,
    /// The network-guided output's mean joint distance (cm) from `guide-only`, and the
    /// frames it is over: how far the network moved the output.
    pub network_share: Option<(f64, usize)>,
}

/// The measures of one clip for the copy, the baselines and, with a model, the network's
/// stages ([`ROWS`]); with `noise.cm` above zero, on a corrupted source, with the filtered
/// baseline. `name` seeds the noise (the path as the user gave it).
pub fn evaluate_clip(
    clip: &MappedClip,
    name: &str,
    ratios: &Ratios,
    run: &Evaluator<'_>,
    noise: &EvalNoise,
) -> Result<ClipEval, PipelineError> {
    let body = Body::reference().scaled(ratios);
    let positions = clip.positions_60fps();
    let clean = retarget_positions_onto(&positions, &body)?;
    let (noisy, filtered) = if noise.cm > 0.0 {
        let seed = noise.seed ^ name_hash(name);
        let noisy = jittered(&positions, noise.cm, noise.band_hz, seed);
        let noisy = retarget_positions_onto(&noisy, &body)?;
        let filtered = filtered_baseline(&noisy, &body, noise.filter_hz)?;
        (Some(noisy), Some(filtered))
    } else {
        (None, None)
    };
    let source = noisy.as_ref().unwrap_or(&clean);
    let denoised = run
        .denoiser
        .map(|denoiser| cleaned_baseline(source, &body, Some(denoiser)))
        .transpose()?;
    // A noisy source's guide is the baseline cleaned as a row above already is: the denoised
    // one, else the filtered one where its cutoff is the guide's.
    let same_cutoff = noise.filter_hz.to_bits() == EVAL_CUTOFF_HZ.to_bits();
    let cleaned = denoised
        .as_ref()
        .or(filtered.as_ref().filter(|_| same_cutoff));
    let config = run.config;
    let quiet = |_| {};
    let network = run
        .model
        .map(|model| predict(model, source, &body, config, run.denoiser, cleaned, &quiet))
        .transpose()?;
    let paper = run
        .model
        .map(|model| predict(model, source, &body, &run.paper, None, None, &quiet))
        .transpose()?;
    let guide_only = network.as_ref().map(|r| r.guide_only(&body, config));
    let refined = match &network {
        Some(result) => result.refined(&body, config),
        None => body_positions(&refined_baseline(
            source,
            &body,
            config,
            run.denoiser,
            cleaned,
        )?),
    };
    let rows = measure_stages(&Stages {
        clean: &clean,
        source,
        filtered: filtered.as_ref(),
        denoised: denoised.as_ref(),
        paper: paper.as_ref(),
        network: network.as_ref(),
        guide_only: guide_only.as_deref(),
        refined: Some(&refined),
        ratios,
    });
    let network_share = network
        .as_ref()
        .zip(guide_only.as_ref())
        .map(|(network, guide)| (mean_joint_distance(&network.positions, guide), guide.len()));
    Ok(ClipEval {
        name: name.to_string(),
        rows,
        network_share,
    })
}

impl<'a> Evaluator<'a> {
    /// The evaluator of `config`'s methods, with the paper's row at its iterations and
    /// solver.
    pub fn new(
        config: &'a RetargetConfig,
        model: Option<&'a TrainedModel>,
        denoiser: Option<&'a Denoiser<f32>>,
    ) -> Evaluator<'a> {
        let mut paper = RetargetConfig::paper();
        paper.optimizer.iterations = config.optimizer.iterations;
        paper.optimizer.solver = config.optimizer.solver;
        Evaluator {
            config,
            paper,
            model,
            denoiser,
        }
    }
}

/// How far the network moved the network-guided output: its mean joint distance (cm,
/// frame-weighted over the clips) from the same steps with the network left out
/// (`guide-only`), where a model was measured.
pub fn network_share(clips: &[ClipEval]) -> Option<f64> {
    let shares: Vec<(f64, usize)> = clips.iter().filter_map(|c| c.network_share).collect();
    let frames: usize = shares.iter().map(|s| s.1).sum();
    (frames > 0).then(|| shares.iter().map(|(d, n)| d * *n as f64).sum::<f64>() / frames as f64)
}

/// What every clip is evaluated with.
#[derive(Debug)]
pub struct Evaluator<'a> {
    /// The network-guided method's configuration (and the refined baseline's).
    pub config: &'a RetargetConfig,
    /// The paper's preset with `config`'s iterations and solver: the `paper` row.
    pub paper: RetargetConfig,
    /// The trained network: the network's rows, where given.
    pub model: Option<&'a TrainedModel>,
    /// The learned denoiser: the `denoised` row, and a noisy source's guide.
    pub denoiser: Option<&'a Denoiser<f32>>,
}

/// How sources are corrupted for `eval --jitter`, and the filtered baseline's cutoff.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalNoise {
    /// RMS displacement, cm (0: clean sources).
    pub cm: f64,
    /// The noise's band (Hz; 0: white), [`jittered`].
    pub band_hz: f64,
    /// The noise's seed, mixed with each clip's name.
    pub seed: u64,
    /// The filtered baseline's cutoff (Hz at 60 fps).
    pub filter_hz: f64,
}

/// What one clip's rows are measured from.
#[derive(Debug)]
pub struct Stages<'a> {
    /// The baseline on the clean source: its contacts and trajectory are the measures'.
    pub clean: &'a Baseline,
    /// The baseline on the source retargeted (the clean one, or a jittered one).
    pub source: &'a Baseline,
    /// The baseline on the jittered source low-passed.
    pub filtered: Option<&'a Baseline>,
    /// The baseline on the source (clean or jittered) cleaned by the learned denoiser.
    pub denoised: Option<&'a Baseline>,
    /// The paper's prediction on `source`.
    pub paper: Option<&'a Prediction>,
    /// The network-guided result on `source`.
    pub network: Option<&'a Prediction>,
    /// The output's steps without the network on `source` ([`Prediction::guide_only`]).
    pub guide_only: Option<&'a [Positions]>,
    /// The baseline on `source` refined ([`refined_baseline`]).
    pub refined: Option<&'a [Positions]>,
    /// The target body's ratios.
    pub ratios: &'a Ratios,
}

/// The measures of the plain copy, the baseline's output and what else `stages` holds, in
/// the order of [`ROWS`]: each against the baseline on the same source and, where the
/// source was jittered, against the clean source's baseline too.
pub fn measure_stages(stages: &Stages<'_>) -> Vec<(&'static str, Measures)> {
    let ratios = stages.ratios;
    let body = Body::reference().scaled(ratios);
    let clean = stages.clean;
    let velocity = root_velocity(&clean.normalized.positions, 0.5 * (ratios[2] + ratios[3]));
    let context = MeasureContext {
        body: &body,
        contacts: &clean.contacts,
        root_velocity: &velocity,
        fps: 60.0,
    };
    let reference = &stages.source.retargeted.positions;
    let jittered = !std::ptr::eq(stages.clean, stages.source);
    let row = |positions: &[Positions]| {
        let mut m = measure(positions, &context, Some(reference));
        if jittered {
            m.clean_position_error_cm =
                Some(mean_joint_distance(positions, &clean.retargeted.positions));
        }
        m
    };
    let copy = body_positions(&copy_onto(
        &stages.source.normalized.motion,
        &Body::reference(),
        &body,
    ));
    let mut rows = vec![(ROWS[0].0, row(&copy)), (ROWS[1].0, row(reference))];
    if let Some(filtered) = stages.filtered {
        rows.push((ROWS[2].0, row(&filtered.retargeted.positions)));
    }
    if let Some(denoised) = stages.denoised {
        rows.push((ROWS[3].0, row(&denoised.retargeted.positions)));
    }
    if let Some(result) = stages.paper {
        rows.push((ROWS[4].0, row(&result.positions)));
    }
    if let Some(result) = stages.network {
        rows.push((ROWS[5].0, row(&result.first_positions)));
        rows.push((ROWS[6].0, row(&result.optimized_positions)));
        rows.push((ROWS[7].0, row(&result.positions)));
    }
    if let Some(positions) = stages.guide_only {
        rows.push((ROWS[8].0, row(positions)));
    }
    if let Some(positions) = stages.refined {
        rows.push((ROWS[9].0, row(positions)));
    }
    rows
}

/// Frame-weighted means of the clips' measures, per method (the largest error is the largest).
pub fn overall(clips: &[ClipEval]) -> Vec<(&'static str, Measures)> {
    let methods: Vec<&'static str> = clips
        .first()
        .map(|c| c.rows.iter().map(|r| r.0).collect())
        .unwrap_or_default();
    methods
        .into_iter()
        .enumerate()
        .map(|(i, method)| {
            let mut total = Measures::default();
            let frames: usize = clips.iter().map(|c| c.rows[i].1.frames).sum();
            let w = |m: &Measures| m.frames as f64 / frames.max(1) as f64;
            let (mut position, mut mse, mut clean) = (0.0, 0.0, None);
            for clip in clips {
                let m = &clip.rows[i].1;
                total.bone_error_mean_percent += w(m) * m.bone_error_mean_percent;
                total.bone_error_max_percent =
                    total.bone_error_max_percent.max(m.bone_error_max_percent);
                total.foot_skating_cm_per_s += w(m) * m.foot_skating_cm_per_s;
                total.floor_penetration_cm += w(m) * m.floor_penetration_cm;
                total.trajectory_error_cm_per_frame += w(m) * m.trajectory_error_cm_per_frame;
                position += w(m) * m.position_error_cm.unwrap_or(0.0);
                mse += w(m) * m.position_mse_over_height2.unwrap_or(0.0);
                if let Some(d) = m.clean_position_error_cm {
                    clean = Some(clean.unwrap_or(0.0) + w(m) * d);
                }
                total.jerk_cm_per_s3 += w(m) * m.jerk_cm_per_s3;
                total.lift_off_acceleration_cm_per_s2 += w(m) * m.lift_off_acceleration_cm_per_s2;
            }
            total.frames = frames;
            total.position_error_cm = Some(position);
            total.position_mse_over_height2 = Some(mse);
            total.clean_position_error_cm = clean;
            (method, total)
        })
        .collect()
}

/// The rows of one clip (or of the overall means) as a text table under `title`.
pub fn table(title: &str, rows: &[(&'static str, Measures)]) -> String {
    let clean = rows
        .iter()
        .any(|(_, m)| m.clean_position_error_cm.is_some());
    let mut out = format!(
        "{title}\n  {:<12} {:>7} {:>16} {:>13} {:>9} {:>11} {:>13} {:>9} {:>12} {:>16}{}\n",
        "method",
        "frames",
        "bones mean/max %",
        "skating cm/s",
        "floor cm",
        "traj cm/fr",
        "vs baseline cm",
        "MSE/h²",
        "jerk cm/s³",
        "lift-off cm/s²",
        if clean { "   vs clean cm" } else { "" }
    );
    for (method, m) in rows {
        let clean = m
            .clean_position_error_cm
            .map_or(String::new(), |d| format!(" {d:>13.2}"));
        out.push_str(&format!(
            "  {:<12} {:>7} {:>7.3} / {:>6.2} {:>13.2} {:>9.4} {:>11.3} {:>13.2} {:>9.5} {:>12.0} {:>16.0}{clean}\n",
            method,
            m.frames,
            m.bone_error_mean_percent,
            m.bone_error_max_percent,
            m.foot_skating_cm_per_s,
            m.floor_penetration_cm,
            m.trajectory_error_cm_per_frame,
            m.position_error_cm.unwrap_or(0.0),
            m.position_mse_over_height2.unwrap_or(0.0),
            m.jerk_cm_per_s3,
            m.lift_off_acceleration_cm_per_s2
        ));
    }
    out
}
