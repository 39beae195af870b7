//! `retarget`: a clip onto a body of other proportions, BVH in and BVH out.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use mocap_ik::{RestPose, UpAxis};
use mocap_pipeline::{
    FeetReport, Method, Prediction, Retargeter, SourceOptions, check_cutoff, source_baseline,
};
use mocap_skeleton::{Body, BoneGroup, MappedClip, Ratios};
use serde_json::json;

use crate::clip::{choose_map, load_clip};
use crate::model::{MethodArgs, window_bar};
use crate::onto::{fit_json, fit_line, load_rig, rest_parser, up_parser};
use crate::output::{print_result, write_output};

/// Arguments of `retarget`.
#[derive(Debug, clap::Args)]
pub(crate) struct RetargetArgs {
    /// The source clip.
    #[arg(required_unless_present = "print_config")]
    clip: Option<PathBuf>,
    /// Where to write the retargeted clip (BVH, centimetres, the source's frame rate).
    #[arg(long, required_unless_present = "print_config")]
    out: Option<PathBuf>,
    /// Joint map of the source: a built-in name, a TOML file, or `guess`.
    #[arg(long, default_value = "guess", hide_short_help = true)]
    map: String,
    #[command(flatten)]
    body: BodyArgs,
    /// Write the motion on this rig (BVH; a bare skeleton with no frames will do): its
    /// hierarchy, joint names, offsets, channel layout, units and rest pose, every bone its
    /// length. Joints outside its map (fingers, twist bones) keep the rest pose.
    #[arg(long, value_name = "RIG_BVH", conflicts_with_all = ["arms", "legs", "spine", "right_arm", "left_arm", "right_leg", "left_leg", "target"])]
    onto: Option<PathBuf>,
    /// Joint map of the --onto rig: a built-in name, a TOML file, or `guess`.
    #[arg(
        long,
        default_value = "guess",
        requires = "onto",
        hide_short_help = true
    )]
    onto_map: String,
    /// The --onto rig's rest pose: what joints outside the map keep, and what the bones turn
    /// from (their roll about themselves is the rest pose's).
    #[arg(long, value_parser = rest_parser(), default_value = "first-frame", requires = "onto", hide_short_help = true)]
    rest: RestPose,
    /// The --onto rig's up axis.
    #[arg(long, value_parser = up_parser(), default_value = "auto", requires = "onto", hide_short_help = true)]
    onto_up: UpAxis,
    #[command(flatten)]
    method: MethodArgs,
    /// Print the configuration the run uses (TOML, every field) and stop.
    #[arg(long)]
    print_config: bool,
    #[command(flatten)]
    source: SourceArgs,
    /// Replace the output if it exists.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// What is done to the source first ([`SourceOptions`]).
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct SourceArgs {
    /// Corrupt the source first: Gaussian noise of this RMS size (cm) on every joint
    /// position at 60 fps, drawn as `eval --jitter` draws it (the same seed and path give the
    /// same noise).
    #[arg(long, value_name = "CM", default_value_t = 0.0, hide_short_help = true)]
    jitter: f64,
    /// With --jitter: the noise low-passed at this many Hz and scaled back to the same size;
    /// 0 leaves it white.
    #[arg(long, value_name = "HZ", default_value_t = 0.0, hide_short_help = true)]
    jitter_hz: f64,
    /// Seed of --jitter (each clip's noise also depends on its path).
    #[arg(long, default_value_t = 0, hide_short_help = true)]
    seed: u64,
    /// Low-pass the source first (Hz at 60 fps; after --jitter): a 2nd-order Butterworth run
    /// forward and back; 0 leaves the source as it is.
    #[arg(long, value_name = "HZ", default_value_t = 0.0, hide_short_help = true)]
    low_pass: f64,
}

impl SourceArgs {
    /// The options, checked.
    fn options(&self) -> anyhow::Result<SourceOptions> {
        if !(self.jitter >= 0.0 && self.jitter.is_finite()) {
            bail!("--jitter must be a size in cm, 0 or more");
        }
        check_cutoff("--jitter-hz", self.jitter_hz)?;
        check_cutoff("--low-pass", self.low_pass)?;
        Ok(SourceOptions {
            jitter_cm: self.jitter,
            jitter_hz: self.jitter_hz,
            seed: self.seed,
            low_pass_hz: self.low_pass,
        })
    }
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
    #[arg(long, conflicts_with = "target", hide_short_help = true)]
    right_arm: Option<f64>,
    /// The left arm alone.
    #[arg(long, conflicts_with = "target", hide_short_help = true)]
    left_arm: Option<f64>,
    /// The right leg alone.
    #[arg(long, conflicts_with = "target", hide_short_help = true)]
    right_leg: Option<f64>,
    /// The left leg alone.
    #[arg(long, conflicts_with = "target", hide_short_help = true)]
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
    if args.print_config {
        print_result(&args.method.config()?.to_toml())?;
        return Ok(ExitCode::SUCCESS);
    }
    let loaded = args.method.load()?;
    let config = &loaded.config;
    let (Some(clip_path), Some(out)) = (&args.clip, &args.out) else {
        bail!("say which clip to retarget and where to write it (--out)");
    };
    if out.exists() && !args.force {
        bail!("{} exists; pass --force to replace it", out.display());
    }
    let options = args.source.options()?;
    choose_map(&args.map)?;
    let start = Instant::now();
    let rig = args
        .onto
        .as_ref()
        .map(|rig| load_rig(rig, &args.onto_map, args.rest, args.onto_up))
        .transpose()?;
    let body = match &rig {
        Some(rig) => rig.body(),
        None => args.body.body()?,
    };
    let ratios = body.ratios_to(&Body::reference());
    let clip = load_clip(clip_path, &args.map)?;
    let source = source_baseline(
        &clip.mapped,
        &clip_path.display().to_string(),
        &body,
        &options,
    )
    .with_context(|| format!("retargeting {}", clip_path.display()))?;
    let retargeter = Retargeter {
        config: config.clone(),
        model: loaded.model.as_ref(),
        denoiser: loaded.denoiser.as_ref(),
    };
    let (bar, progress) = window_bar(!args.json);
    let result = retargeter
        .retarget(&source, &body, &progress)
        .with_context(|| format!("retargeting {}", clip_path.display()))?;
    bar.finish_and_clear();
    // The report stands on the baseline the output does: the denoised one where that is the
    // method.
    let baseline = result.baseline.as_ref().unwrap_or(&source);
    let method_name = config.method;
    let method = config.describe_run(loaded.model_path.as_deref(), &options);
    let optimizer = result
        .prediction
        .as_ref()
        .map(Prediction::optimizer_summary);
    let fps = clip.mapped.motion.fps();
    let (motion, positions) = (&result.motion, &result.positions);
    // The source's own rate and frame count.
    let frames = clip.mapped.motion.frame_count();
    let (bvh, written_points, fit) = match &rig {
        None => {
            let bvh = motion.resample_frames(fps, frames).to_bvh(1.0);
            (bvh, positions.clone(), None)
        }
        Some(rig) => {
            let posed = rig.pose(positions, &clip.mapped);
            (posed.bvh, posed.points, Some(posed.fit))
        }
    };
    // Where `rig` is some, so are `fit` and `--onto`.
    let onto = rig.as_ref().zip(fit.as_ref()).zip(args.onto.as_deref());
    write_output(out, bvh.to_text().as_bytes(), args.force)?;
    let seconds = start.elapsed().as_secs_f64();

    // Measured on what was written: on the rig, its mapped points.
    let FeetReport {
        feet,
        copied,
        planted_baseline,
    } = result.feet(method_name, &written_points, &source, &body);
    let body = &baseline.retargeted.body;
    let report = json!({
        "source": clip_path.display().to_string(),
        "out": out.display().to_string(),
        "method": method,
        "jitter_cm": options.jitter_cm,
        "low_pass_hz": options.low_pass_hz,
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
        "refine_hz": if method_name == Method::RefinedBaseline { config.refine_hz } else { 0.0 },
        "denoiser": result.denoised,
        "frames_hips_lowered": planted_baseline.then_some(feet.sunk_frames),
        "deepest_hip_sink_cm": planted_baseline.then_some(feet.deepest_sink),
        "optimizer": optimizer,
        "onto": onto.map(|((rig, fit), path)| fit_json(fit, rig, path)),
        "seconds": seconds,
        "config": config,
    });
    let text = if args.json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        format!(
            "{}: {} frames at {fps} fps, body ratios (right arm, left arm, right leg, left leg, spine) {:?}, hips {:.1} cm high, in {seconds:.2} s\n  method: {method}\n  \
             planted feet: {} of {} contact steps over 0.5 cm (worst {:.2} cm; a plain scaled copy: {}, worst {:.2} cm), deepest under the floor {:.4} cm{}\n",
            out.display(),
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
    let text = match (&result.denoised, args.json) {
        (Some(report), false) => text + &format!("  {report}\n"),
        _ => text,
    };
    let text = match onto {
        Some(((rig, fit), path)) if !args.json => text + &fit_line(fit, rig, path),
        _ => text,
    };
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}
