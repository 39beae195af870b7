//! `eval`: the measures of SPEC.md for the baseline and the network, side by side.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::filter::EVAL_CUTOFF_HZ;
use mocap_dataset::measures::{
    MeasureContext, Measures, mean_joint_distance, measure, root_velocity,
};
use mocap_dataset::{Baseline, copy_onto, name_hash, retarget_positions_onto};
use mocap_skeleton::{Body, Positions, Ratios, body_positions};
use serde_json::json;

use crate::clip::{Clip, choose_map};
use mocap_pipeline::{
    Prediction, RetargetConfig, TrainedModel, check_cutoff, cleaned_baseline, filtered_baseline,
    jittered, predict, refined_baseline,
};

use crate::model::MethodArgs;
use crate::output::print_result;
use crate::prepare::collect_clips;
use crate::retarget::BodyArgs;

/// Arguments of `eval`.
#[derive(Debug, clap::Args)]
pub(crate) struct EvalArgs {
    /// BVH clips, or folders searched for `.bvh` files.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Joint map of the clips: a built-in name, a TOML file, or `guess` (per clip).
    #[arg(long, default_value = "guess")]
    map: String,
    #[command(flatten)]
    body: BodyArgs,
    #[command(flatten)]
    method: MethodArgs,
    /// Corrupt each source before retargeting it: every joint at every frame moved by
    /// Gaussian noise whose RMS length is this many cm (independent per coordinate). Every
    /// method then also gets its distance to the clean source's baseline, and the contacts
    /// and trajectory it is measured on are the clean source's.
    #[arg(long, default_value_t = 0.0, value_name = "CM")]
    jitter: f64,
    /// With --jitter: the noise low-passed at this many Hz (at 60 fps) and scaled back to the
    /// same RMS size, as a capture smoothed on the way carries it (its noise where the
    /// motion is); 0 leaves it white.
    #[arg(long, default_value_t = 0.0, value_name = "HZ")]
    jitter_hz: f64,
    /// Cutoff of the filtered baseline's low-pass (with --jitter), Hz at 60 fps; the default
    /// was chosen once on Bandai clips of the validation split (ARCHITECTURE.md).
    #[arg(long, default_value_t = EVAL_CUTOFF_HZ, value_name = "HZ")]
    filter_hz: f64,
    /// Seed of the jitter (each clip's noise also depends on its path).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print the results as JSON.
    #[arg(long)]
    json: bool,
}

/// The methods compared, in the order of the table (`filtered` with `--jitter` only,
/// `denoised` with `--denoiser` only, the network's five with a model only).
pub(crate) const METHODS: [(&str, &str); 10] = [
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
        "after the kinematic optimizer, positions rebuilt from its features (low-passed by --smooth-hz, on the output's path; its own posture)",
    ),
    (
        "output",
        "network + optimizer, its slow posture (under --posture-hz) the guide's, the target body fitted by IK (its feet planted, unless --no-plant-feet; its root on the guide's path unless --root network); the guide is the baseline, on a noisy source the filtered baseline (the denoised one with --denoiser): what `retarget --method network-guided` writes",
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

pub(crate) struct ClipEval {
    pub(crate) name: String,
    pub(crate) rows: Vec<(&'static str, Measures)>,
    /// The network-guided output's mean joint distance (cm) from `guide-only`, and the
    /// frames it is over: how far the network moved the output.
    pub(crate) network_share: Option<(f64, usize)>,
}

/// The measures of one clip for the copy, the baselines and, with a model, the network's
/// stages; with `jitter` (cm) above zero, on a corrupted source, with the filtered baseline.
pub(crate) fn evaluate_clip(
    path: &std::path::Path,
    map: &str,
    ratios: &Ratios,
    run: &Run<'_>,
    jitter: &Jitter,
) -> anyhow::Result<ClipEval> {
    let clip = Clip::load(path, map)?;
    let body = Body::reference().scaled(ratios);
    let positions = clip.mapped.positions_60fps();
    let what = || path.display().to_string();
    let clean = retarget_positions_onto(&positions, &body).with_context(what)?;
    let (noisy, filtered) = if jitter.cm > 0.0 {
        let seed = jitter.seed ^ name_hash(&what());
        let noisy = jittered(&positions, jitter.cm, jitter.band_hz, seed);
        let noisy = retarget_positions_onto(&noisy, &body).with_context(what)?;
        let filtered = filtered_baseline(&noisy, &body, jitter.filter_hz).with_context(what)?;
        (Some(noisy), Some(filtered))
    } else {
        (None, None)
    };
    let source = noisy.as_ref().unwrap_or(&clean);
    let denoised = run
        .denoiser
        .map(|denoiser| cleaned_baseline(source, &body, Some(denoiser)).with_context(what))
        .transpose()?;
    // A noisy source's guide is the baseline cleaned as a row above already is: the denoised
    // one, else the filtered one where its cutoff is the guide's.
    let same_cutoff = jitter.filter_hz.to_bits() == EVAL_CUTOFF_HZ.to_bits();
    let cleaned = denoised
        .as_ref()
        .or(filtered.as_ref().filter(|_| same_cutoff));
    let config = run.config;
    let quiet = |_| {};
    let network = run
        .model
        .map(|model| predict(model, source, &body, config, run.denoiser, cleaned, &quiet))
        .transpose()
        .with_context(what)?;
    let paper = run
        .model
        .map(|model| predict(model, source, &body, &run.paper, None, None, &quiet))
        .transpose()
        .with_context(what)?;
    let guide_only = network.as_ref().map(|r| r.guide_only(&body, config));
    let refined = match &network {
        Some(result) => result.refined(&body, config),
        None => body_positions(
            &refined_baseline(source, &body, config, run.denoiser, cleaned).with_context(what)?,
        ),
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
        name: what(),
        rows,
        network_share,
    })
}

impl<'a> Run<'a> {
    pub(crate) fn new(
        config: &'a RetargetConfig,
        model: Option<&'a TrainedModel>,
        denoiser: Option<&'a mocap_nn::Denoiser<f32>>,
    ) -> Run<'a> {
        let mut paper = RetargetConfig::paper();
        paper.optimizer.iterations = config.optimizer.iterations;
        paper.optimizer.solver = config.optimizer.solver;
        Run {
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
fn network_share(clips: &[ClipEval]) -> Option<f64> {
    let shares: Vec<(f64, usize)> = clips.iter().filter_map(|c| c.network_share).collect();
    let frames: usize = shares.iter().map(|s| s.1).sum();
    (frames > 0).then(|| shares.iter().map(|(d, n)| d * *n as f64).sum::<f64>() / frames as f64)
}

/// What every clip is evaluated with.
pub(crate) struct Run<'a> {
    pub(crate) config: &'a RetargetConfig,
    /// The paper's preset with `config`'s iterations and solver: the `paper` row.
    pub(crate) paper: RetargetConfig,
    pub(crate) model: Option<&'a TrainedModel>,
    pub(crate) denoiser: Option<&'a mocap_nn::Denoiser<f32>>,
}

/// How sources are corrupted for `eval --jitter`, and the filtered baseline's cutoff.
pub(crate) struct Jitter {
    /// RMS displacement, cm (0: clean sources).
    pub(crate) cm: f64,
    /// The noise's band (Hz; 0: white), [`jittered`].
    pub(crate) band_hz: f64,
    pub(crate) seed: u64,
    pub(crate) filter_hz: f64,
}

/// What one clip's rows are measured from.
pub(crate) struct Stages<'a> {
    /// The baseline on the clean source: its contacts and trajectory are the measures'.
    pub(crate) clean: &'a Baseline,
    /// The baseline on the source retargeted (the clean one, or a jittered one).
    pub(crate) source: &'a Baseline,
    /// The baseline on the jittered source low-passed.
    pub(crate) filtered: Option<&'a Baseline>,
    /// The baseline on the source (clean or jittered) cleaned by the learned denoiser.
    pub(crate) denoised: Option<&'a Baseline>,
    /// The paper's prediction on `source`.
    pub(crate) paper: Option<&'a Prediction>,
    /// The network-guided result on `source`.
    pub(crate) network: Option<&'a Prediction>,
    /// The output's steps without the network on `source` ([`Prediction::guide_only`]).
    pub(crate) guide_only: Option<&'a [Positions]>,
    /// The baseline on `source` refined ([`refined_baseline`]).
    pub(crate) refined: Option<&'a [Positions]>,
    pub(crate) ratios: &'a Ratios,
}

/// The measures of the plain copy, the baseline's output and what else `stages` holds, in
/// the order of [`METHODS`]: each against the baseline on the same source and, where the
/// source was jittered, against the clean source's baseline too.
pub(crate) fn measure_stages(stages: &Stages<'_>) -> Vec<(&'static str, Measures)> {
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
    let mut rows = vec![(METHODS[0].0, row(&copy)), (METHODS[1].0, row(reference))];
    if let Some(filtered) = stages.filtered {
        rows.push((METHODS[2].0, row(&filtered.retargeted.positions)));
    }
    if let Some(denoised) = stages.denoised {
        rows.push((METHODS[3].0, row(&denoised.retargeted.positions)));
    }
    if let Some(result) = stages.paper {
        rows.push((METHODS[4].0, row(&result.positions)));
    }
    if let Some(result) = stages.network {
        rows.push((METHODS[5].0, row(&result.first_positions)));
        rows.push((METHODS[6].0, row(&result.optimized_positions)));
        rows.push((METHODS[7].0, row(&result.positions)));
    }
    if let Some(positions) = stages.guide_only {
        rows.push((METHODS[8].0, row(positions)));
    }
    if let Some(positions) = stages.refined {
        rows.push((METHODS[9].0, row(positions)));
    }
    rows
}

/// Frame-weighted means of the clips' measures, per method (the largest error is the largest).
fn overall(clips: &[ClipEval]) -> Vec<(&'static str, Measures)> {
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

pub(crate) fn table(title: &str, rows: &[(&'static str, Measures)]) -> String {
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

pub(crate) fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let ratios = args.body.ratios()?;
    if !(args.jitter >= 0.0 && args.jitter.is_finite()) {
        bail!("--jitter must be a size in cm, 0 or more");
    }
    check_cutoff("--jitter-hz", args.jitter_hz)?;
    if !(args.filter_hz > 0.0 && args.filter_hz < 30.0) {
        bail!("--filter-hz must be between 0 and 30 (half of 60 fps)");
    }
    choose_map(&args.map)?;
    let loaded = args.method.load()?;
    let run = Run::new(
        &loaded.config,
        loaded.model.as_ref(),
        loaded.denoiser.as_ref(),
    );
    let paths = collect_clips(&args.inputs)?;
    if paths.is_empty() {
        bail!("no .bvh files in {:?}", args.inputs);
    }
    let bar = if args.json || paths.len() == 1 {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(paths.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "evaluating [{bar:30}] {pos}/{len} clips, {elapsed_precise} (eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let mut clips = Vec::new();
    let mut failures = Vec::new();
    for path in &paths {
        match evaluate_clip(
            path,
            &args.map,
            &ratios,
            &run,
            &Jitter {
                cm: args.jitter,
                band_hz: args.jitter_hz,
                seed: args.seed,
                filter_hz: args.filter_hz,
            },
        ) {
            Ok(clip) => clips.push(clip),
            Err(error) => failures.push((path.display().to_string(), format!("{error:#}"))),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if clips.is_empty() {
        bail!(
            "no clip could be evaluated; first failure: {}: {}",
            failures[0].0,
            failures[0].1
        );
    }
    let total = overall(&clips);
    let present = |name: &&str| total.iter().any(|(m, _)| m == name);
    let described: Vec<_> = METHODS
        .iter()
        .filter(|(m, _)| present(m))
        .map(|(m, what)| json!({"method": m, "is": what}))
        .collect();
    let text = if args.json {
        let rows = |rows: &[(&str, Measures)]| {
            rows.iter()
                .map(|(m, v)| (m.to_string(), json!(v)))
                .collect::<serde_json::Map<_, _>>()
        };
        serde_json::to_string_pretty(&json!({
            "ratios": ratios,
            "model": args.method.model.as_ref().map(|p| p.display().to_string()),
            "jitter_cm": args.jitter,
            "jitter_hz": args.jitter_hz,
            "denoiser": args.method.denoiser.as_ref().map(|p| p.display().to_string()),
            "config": loaded.config,
            "network_share_cm": network_share(&clips),
            "seed": args.seed,
            "methods": described,
            "measured_on": "canonical joint positions at 60 fps, cm; contacts of the normalized source; trajectory against the source's root velocity scaled by the mean leg ratio; position error against the baseline's output",
            "clips": clips.iter().map(|c| json!({"clip": c.name, "measures": rows(&c.rows)})).collect::<Vec<_>>(),
            "overall": rows(&total),
            "failed": failures.iter().map(|(p, e)| json!({"clip": p, "error": e})).collect::<Vec<_>>(),
        }))? + "\n"
    } else {
        let mut out = String::new();
        if clips.len() > 1 {
            for clip in &clips {
                out.push_str(&table(&clip.name, &clip.rows));
            }
        }
        out.push_str(&table(
            &format!("overall: {} clips, body ratios {ratios:?}", clips.len()),
            &total,
        ));
        for (method, what) in METHODS.iter().filter(|(m, _)| present(m)) {
            out.push_str(&format!("  {method}: {what}\n"));
        }
        if let Some(share) = network_share(&clips) {
            out.push_str(&format!(
                "  the network's share: the output stands {share:.3} cm from the same steps without the network (guide-only)\n"
            ));
        }
        out.push_str("  measured on canonical joint positions at 60 fps; contacts are the source's; traj against the source's root velocity times the leg ratio\n");
        if args.jitter > 0.0 {
            out.push_str(&format!(
                "  each source jittered by {} cm RMS ({}seed {}); contacts and trajectory are the clean source's; vs baseline: the baseline on the same jittered source; vs clean: the baseline on the clean source\n",
                args.jitter,
                if args.jitter_hz > 0.0 {
                    format!("low-passed at {} Hz, ", args.jitter_hz)
                } else {
                    String::new()
                },
                args.seed
            ));
        }
        for (path, error) in &failures {
            out.push_str(&format!("  skipped {path}: {error}\n"));
        }
        out
    };
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}
