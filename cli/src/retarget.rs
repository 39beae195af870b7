//! `retarget`: a clip onto a body of other proportions, BVH in and BVH out.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use mocap_dataset::filter::low_pass;
use mocap_dataset::{
    FootSummary, Grounding, NORMALIZE_WEIGHTS, copy_onto, floor_and_scale, name_hash,
    retarget_baseline_onto, retarget_cleaned_onto, retarget_positions_onto,
};
use mocap_skeleton::{Body, BoneGroup, MappedClip, Ratios, body_positions};
use serde_json::json;

use crate::clip::{Clip, choose_map};
use crate::denoise::DenoiseReport;
use crate::eval::jittered;
use crate::model::{
    NetworkArgs, check_cutoff, denoised_baseline, refined_baseline, retarget_with_model,
};
use crate::onto::{OntoRig, RestPose, UpAxis};
use crate::output::{print_result, write_output};

/// Arguments of `retarget`.
#[derive(Debug, clap::Args)]
pub(crate) struct RetargetArgs {
    /// The source clip.
    clip: PathBuf,
    /// Where to write the retargeted clip (BVH, centimetres, the source's frame rate).
    #[arg(long)]
    out: PathBuf,
    /// Joint map of the source: a built-in name, a TOML file, or `guess`.
    #[arg(long, default_value = "guess")]
    map: String,
    #[command(flatten)]
    body: BodyArgs,
    /// Write the motion on this rig (BVH; a bare skeleton with no frames will do): its
    /// hierarchy, joint names, offsets, channel layout, units and rest pose, every bone its
    /// length. Joints outside its map (fingers, twist bones) keep the rest pose.
    #[arg(long, value_name = "RIG_BVH", conflicts_with_all = ["arms", "legs", "spine", "right_arm", "left_arm", "right_leg", "left_leg", "target"])]
    onto: Option<PathBuf>,
    /// Joint map of the --onto rig: a built-in name, a TOML file, or `guess`.
    #[arg(long, default_value = "guess", requires = "onto")]
    onto_map: String,
    /// The --onto rig's rest pose: what joints outside the map keep, and what the bones turn
    /// from (their roll about themselves is the rest pose's).
    #[arg(long, value_enum, default_value_t = RestPose::FirstFrame, requires = "onto")]
    rest: RestPose,
    /// The --onto rig's up axis.
    #[arg(long, value_enum, default_value_t = UpAxis::Auto, requires = "onto")]
    onto_up: UpAxis,
    #[command(flatten)]
    network: NetworkArgs,
    /// Corrupt the source first: Gaussian noise of this RMS size (cm) on every joint
    /// position at 60 fps, drawn as `eval --jitter` draws it (the same seed and path give the
    /// same noise), to see what capture noise does to the baseline and to the network.
    #[arg(long, value_name = "CM", default_value_t = 0.0)]
    jitter: f64,
    /// With --jitter: the noise low-passed at this many Hz and scaled back to the same size,
    /// as `eval --jitter-hz` draws it; 0 leaves it white.
    #[arg(long, value_name = "HZ", default_value_t = 0.0)]
    jitter_hz: f64,
    /// Seed of --jitter (each clip's noise also depends on its path).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Low-pass the source first (Hz at 60 fps; after --jitter): a 2nd-order Butterworth run
    /// forward and back, as `eval`'s filtered baseline does at 6 Hz. On noisy capture that
    /// baseline stood nearest the clean motion of every method measured, the network's
    /// included (README); 0 leaves the source as it is.
    #[arg(long, value_name = "HZ", default_value_t = 0.0)]
    low_pass: f64,
    /// Without --model: refine the baseline by the network's output's steps, with no
    /// network (not in the paper): each joint's place about the root's path low-passed at
    /// this cutoff (Hz at 60 fps), the path kept, the body fitted, the feet planted again
    /// with the output's contacts and roll. At 12 Hz, on clips never trained on, its feet
    /// skated two thirds of the baseline's and its jerk was 0.35 to 0.6 of it, 0.2 to 0.3 cm
    /// from the baseline's joints: better than the baseline on feet, jerk and lift-off, and
    /// than the network's output on every measure (README). On a noisy source it refines the
    /// filtered baseline.
    /// 0 leaves it out.
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 0.0,
        conflicts_with = "model"
    )]
    refine_hz: f64,
    /// Replace the output if it exists.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// The target body: ratios relative to the reference body, or a rig to measure.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct BodyArgs {
    /// Both arms' length, relative to the reference body.
    #[arg(long, conflicts_with_all = ["right_arm", "left_arm", "target"])]
    arms: Option<f64>,
    /// Both legs' length, relative to the reference body.
    #[arg(long, conflicts_with_all = ["right_leg", "left_leg", "target"])]
    legs: Option<f64>,
    /// The spine's length (and the hip and shoulder links), relative to the reference body.
    #[arg(long, conflicts_with = "target")]
    spine: Option<f64>,
    /// The right arm alone.
    #[arg(long, conflicts_with = "target")]
    right_arm: Option<f64>,
    /// The left arm alone.
    #[arg(long, conflicts_with = "target")]
    left_arm: Option<f64>,
    /// The right leg alone.
    #[arg(long, conflicts_with = "target")]
    right_leg: Option<f64>,
    /// The left leg alone.
    #[arg(long, conflicts_with = "target")]
    left_leg: Option<f64>,
    /// A rig (BVH) whose bone lengths give the ratios; its joint map is guessed.
    #[arg(long, value_name = "RIG_BVH")]
    target: Option<PathBuf>,
}

impl BodyArgs {
    /// The five ratios from the flags: a group left out keeps the reference's length (1).
    pub(crate) fn ratios(&self) -> anyhow::Result<Ratios> {
        Ok(self.body()?.ratios_to(&Body::reference()))
    }

    /// The target body: the reference scaled by the ratios, or the `--target` rig's own
    /// lengths (the median over its frames, every bone its own).
    pub(crate) fn body(&self) -> anyhow::Result<Body> {
        if let Some(rig) = &self.target {
            let target = MappedClip::read(rig, None)
                .with_context(|| format!("target rig {}", rig.display()))?;
            return Ok(Body::measure_median(&target.positions_60fps()));
        }
        Ok(Body::reference().scaled(&ratios_from(self)?))
    }
}

fn ratios_from(args: &BodyArgs) -> anyhow::Result<Ratios> {
    let given = [
        args.right_arm.or(args.arms),
        args.left_arm.or(args.arms),
        args.right_leg.or(args.legs),
        args.left_leg.or(args.legs),
        args.spine,
    ];
    if given.iter().all(Option::is_none) {
        bail!(
            "say which body: --arms, --legs, --spine (or --right-arm ... --left-leg), --target \
             rig.bvh, or (retarget) --onto rig.bvh"
        );
    }
    let ratios = given.map(|r| r.unwrap_or(1.0));
    if let Some(bad) = ratios.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        bail!("bone ratios must be positive numbers, got {bad}");
    }
    Ok(ratios)
}

pub(crate) fn run(args: &RetargetArgs) -> anyhow::Result<ExitCode> {
    if args.out.exists() && !args.force {
        bail!("{} exists; pass --force to replace it", args.out.display());
    }
    if !(args.jitter >= 0.0 && args.jitter.is_finite()) {
        bail!("--jitter must be a size in cm, 0 or more");
    }
    check_cutoff("--jitter-hz", args.jitter_hz)?;
    check_cutoff("--low-pass", args.low_pass)?;
    check_cutoff("--refine-hz", args.refine_hz)?;
    choose_map(&args.map)?;
    let start = Instant::now();
    let rig = args
        .onto
        .as_ref()
        .map(|rig| OntoRig::load(rig, &args.onto_map, args.rest, args.onto_up))
        .transpose()?;
    let body = match &rig {
        Some(rig) => rig.body(),
        None => args.body.body()?,
    };
    let ratios = body.ratios_to(&Body::reference());
    let trained = args.network.load()?;
    let mut optimizer = args.network.optimizer.clone();
    optimizer.load_denoiser()?;
    let clip = Clip::load(&args.clip, &args.map)?;
    let baseline = if args.jitter > 0.0 || args.low_pass > 0.0 {
        let mut positions = clip.mapped.positions_60fps();
        if args.jitter > 0.0 {
            let path = args.clip.display().to_string();
            let seed = args.seed ^ name_hash(&path);
            positions = jittered(&positions, args.jitter, args.jitter_hz, seed);
        }
        if args.low_pass > 0.0 {
            // Put on the reference body as the source before the low-pass is, as `eval`'s
            // filtered row is.
            let (floor, alpha) =
                floor_and_scale(&positions, &Body::reference(), &NORMALIZE_WEIGHTS)?;
            let low_passed = low_pass(&positions, args.low_pass, 60.0);
            retarget_cleaned_onto(&low_passed, Grounding { floor, alpha }, &body)
        } else {
            retarget_positions_onto(&positions, &body)
        }
    } else {
        retarget_baseline_onto(&clip.mapped.motion, &clip.mapped.map, &body)
    }
    .with_context(|| format!("retargeting {}", args.clip.display()))?;
    // Without a model or --refine-hz a denoiser cleans the source before the baseline (eval's
    // `denoised` row), and the report below is that baseline's; with either, it guides a
    // noisy source instead.
    let denoiser = (optimizer.loaded_denoiser.as_deref())
        .filter(|_| trained.is_none() && args.refine_hz == 0.0);
    let (baseline, denoised) = match denoiser {
        Some(denoiser) => {
            let (cleaned, report) = denoised_baseline(&baseline, &body, denoiser)?;
            (cleaned, Some(report))
        }
        None => (baseline, None),
    };
    let fps = clip.mapped.motion.fps();
    let (motion, positions, method, optimizer) = match &trained {
        None if args.refine_hz > 0.0 => {
            let motion = refined_baseline(&baseline, &body, &optimizer, args.refine_hz, None)?;
            (
                motion.clone(),
                body_positions(&motion),
                format!(
                    "IK baseline refined (no model): its joints low-passed at {} Hz about its path, the body fitted, the feet planted again",
                    args.refine_hz
                ),
                serde_json::Value::Null,
            )
        }
        None => (
            baseline.retargeted.motion.clone(),
            baseline.retargeted.positions.clone(),
            if denoiser.is_some() {
                "IK baseline (no model) on the normalized source cleaned by the denoiser"
            } else {
                "IK baseline (no model)"
            }
            .to_string(),
            serde_json::Value::Null,
        ),
        Some(trained) => {
            let result =
                retarget_with_model(trained, &baseline, &body, &optimizer, None, !args.json)?;
            let reports = &result.windows.reports;
            // Over the windows: the report's objective terms are each a window's mean.
            let mean = |f: fn(&mocap_latent_opt::Report) -> f64| {
                reports.iter().map(f).sum::<f64>() / reports.len() as f64
            };
            let summary = json!({
                "windows": reports.len(),
                "iterations": reports.iter().map(|r| r.iterations).sum::<u64>(),
                "decoder_passes": reports.iter().map(|r| r.decoder_passes).sum::<u64>(),
                "objective_before": mean(|r| r.before.total),
                "objective_after": mean(|r| r.after.total),
                "bone_term_before_cm2": mean(|r| r.before.bones),
                "bone_term_after_cm2": mean(|r| r.after.bones),
                "contact_term_before_cm2": mean(|r| r.before.contacts),
                "contact_term_after_cm2": mean(|r| r.after.contacts),
                "trajectory_term_before": mean(|r| r.before.trajectory),
                "trajectory_term_after": mean(|r| r.after.trajectory),
                "pose_term_before_cm2": mean(|r| r.before.pose),
                "pose_term_after_cm2": mean(|r| r.after.pose),
                "stopped": reports.iter().map(|r| r.stopped.clone()).collect::<Vec<_>>(),
                "ik_fit_worst_cm": result.fit.iter().map(|r| r.max_error).fold(0.0, f64::max),
                "seconds_per_window": mean(|r| r.seconds),
            });
            let method = format!(
                "network {} + kinematic optimizer ({} iterations per window, {:?})",
                args.network.model.as_ref().expect("a model").display(),
                optimizer.iterations,
                optimizer.solver
            );
            (result.motion, result.positions, method, summary)
        }
    };
    let mut method = method;
    if args.jitter > 0.0 {
        method += &format!(
            ", on the source jittered by {} cm RMS (seed {}; capture noise added)",
            args.jitter, args.seed
        );
    }
    if args.low_pass > 0.0 {
        method += &format!(", the source low-passed at {} Hz", args.low_pass);
    }
    // The source's own rate and frame count.
    let frames = clip.mapped.motion.frame_count();
    let (bvh, written_points, fit) = match &rig {
        None => {
            let bvh = motion.resample_frames(fps, frames).to_bvh(1.0);
            (bvh, positions, None)
        }
        Some(rig) => {
            let posed = rig.pose(&positions, &clip.mapped);
            (posed.bvh, posed.points, Some(posed.fit))
        }
    };
    // Where `rig` is some, so are `fit` and `--onto`.
    let onto = rig.as_ref().zip(fit.as_ref()).zip(args.onto.as_deref());
    write_output(&args.out, bvh.to_text().as_bytes(), args.force)?;
    let seconds = start.elapsed().as_secs_f64();

    // Measured on what was written: on the rig, its mapped points.
    let mut feet = FootSummary::measure(&written_points, &baseline.contacts);
    // The baseline's output is the planted motion itself; a network's, or the refined
    // baseline, is fitted anew.
    let planted_baseline = trained.is_none() && args.refine_hz == 0.0;
    if planted_baseline {
        feet.add_sinks(&baseline.retargeted.hip_sinks);
    }
    let copy = copy_onto(&baseline.normalized.motion, &Body::reference(), &body);
    let copied = FootSummary::measure(&body_positions(&copy), &baseline.contacts);
    let body = &baseline.retargeted.body;
    let report = json!({
        "source": args.clip.display().to_string(),
        "out": args.out.display().to_string(),
        "method": method,
        "jitter_cm": args.jitter,
        "low_pass_hz": args.low_pass,
        "map": clip.mapped.map.name,
        "ratios": BoneGroup::ALL.iter().map(|g| (g.name().to_string(), json!(ratios[*g as usize]))).collect::<serde_json::Map<_, _>>(),
        "frames": bvh.frame_count(),
        "fps": fps,
        "hip_height_cm": body.hip_height(),
        "normalization_alpha": baseline.normalized.alpha,
        "contact_steps": feet.steps,
        "contact_steps_over_0.5_cm": feet.steps_over_half_cm,
        "worst_contact_step_cm": feet.worst_step,
        "plain_copy_contact_steps_over_0.5_cm": copied.steps_over_half_cm,
        "plain_copy_worst_contact_step_cm": copied.worst_step,
        "deepest_under_floor_cm": feet.deepest,
        "refine_hz": args.refine_hz,
        "denoiser": denoised.as_ref().map(DenoiseReport::to_json),
        "frames_hips_lowered": planted_baseline.then_some(feet.sunk_frames),
        "deepest_hip_sink_cm": planted_baseline.then_some(feet.deepest_sink),
        "optimizer": optimizer,
        "onto": onto.map(|((rig, fit), path)| fit.to_json(rig, path)),
        "seconds": seconds,
    });
    let text = if args.json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        format!(
            "{}: {} frames at {fps} fps, body ratios (right arm, left arm, right leg, left leg, spine) {:?}, hips {:.1} cm high, in {seconds:.2} s\n  method: {method}\n  \
             planted feet: {} of {} contact steps over 0.5 cm (worst {:.2} cm; a plain scaled copy: {}, worst {:.2} cm), deepest under the floor {:.4} cm{}\n",
            args.out.display(),
            bvh.frame_count(),
            ratios,
            body.hip_height(),
            feet.steps_over_half_cm,
            feet.steps,
            feet.worst_step,
            copied.steps_over_half_cm,
            copied.worst_step,
            feet.deepest,
            if planted_baseline {
                format!(
                    "; hips lowered to reach on {} of {} frames at 60 fps, {:.2} cm at most",
                    feet.sunk_frames, feet.frames, feet.deepest_sink
                )
            } else {
                String::new()
            }
        )
    };
    let text = match (&denoised, args.json) {
        (Some(report), false) => text + &report.line(),
        _ => text,
    };
    let text = match onto {
        Some(((rig, fit), path)) if !args.json => text + &fit.line(rig, path),
        _ => text,
    };
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}
