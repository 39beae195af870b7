//! `eval`: the measures of SPEC.md for the baseline and the network, side by side.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::measures::{MeasureContext, Measures, measure, root_velocity};
use mocap_dataset::{Baseline, retarget_baseline};
use mocap_skeleton::{Body, Positions, Ratios};
use serde_json::json;

use crate::clip::{Clip, choose_map};
use crate::model::{ModelRetarget, NetworkArgs, OptimizerArgs, TrainedModel, retarget_with_model};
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
    network: NetworkArgs,
    /// Print the results as JSON.
    #[arg(long)]
    json: bool,
}

/// The methods compared, in the order of the table.
pub(crate) const METHODS: [(&str, &str); 4] = [
    (
        "baseline",
        "IK baseline: normalized rotations copied, legs by IK (its output)",
    ),
    (
        "network",
        "the network's first answer, positions rebuilt from its features",
    ),
    (
        "network+opt",
        "after the kinematic optimizer, positions rebuilt from its features",
    ),
    (
        "output",
        "network + optimizer, the target body fitted by IK, its feet planted with --plant-feet: what `retarget --model` writes",
    ),
];

pub(crate) struct ClipEval {
    pub(crate) name: String,
    pub(crate) rows: Vec<(&'static str, Measures)>,
}

/// The measures of one clip for the baseline and, with a model, the network's stages.
pub(crate) fn evaluate_clip(
    path: &std::path::Path,
    map: &str,
    ratios: &Ratios,
    trained: Option<&TrainedModel>,
    optimizer: &OptimizerArgs,
) -> anyhow::Result<ClipEval> {
    let clip = Clip::load(path, map)?;
    let baseline = retarget_baseline(&clip.mapped.motion, &clip.mapped.map, ratios)
        .with_context(|| format!("{}", path.display()))?;
    let result = trained
        .map(|trained| {
            let body = Body::reference().scaled(ratios);
            retarget_with_model(trained, &baseline, &body, optimizer, false)
        })
        .transpose()?;
    let rows = measure_stages(&baseline, ratios, result.as_ref());
    Ok(ClipEval {
        name: path.display().to_string(),
        rows,
    })
}

/// The measures of the baseline's output and, given the network's result on the same clip,
/// of its three stages, in the order of [`METHODS`].
pub(crate) fn measure_stages(
    baseline: &Baseline,
    ratios: &Ratios,
    network: Option<&ModelRetarget>,
) -> Vec<(&'static str, Measures)> {
    let body = Body::reference().scaled(ratios);
    let velocity = root_velocity(
        &baseline.normalized.positions,
        0.5 * (ratios[2] + ratios[3]),
    );
    let context = MeasureContext {
        body: &body,
        contacts: &baseline.contacts,
        root_velocity: &velocity,
        fps: 60.0,
    };
    let reference = &baseline.retargeted.positions;
    let row = |positions: &[Positions]| measure(positions, &context, Some(reference));
    let mut rows = vec![(METHODS[0].0, row(reference))];
    if let Some(result) = network {
        rows.push((METHODS[1].0, row(&result.first_positions)));
        rows.push((METHODS[2].0, row(&result.optimized_positions)));
        rows.push((METHODS[3].0, row(&result.positions)));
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
            let (mut position, mut mse) = (0.0, 0.0);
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
                total.jerk_cm_per_s3 += w(m) * m.jerk_cm_per_s3;
            }
            total.frames = frames;
            total.position_error_cm = Some(position);
            total.position_mse_over_height2 = Some(mse);
            (method, total)
        })
        .collect()
}

pub(crate) fn table(title: &str, rows: &[(&'static str, Measures)]) -> String {
    let mut out = format!(
        "{title}\n  {:<12} {:>7} {:>16} {:>13} {:>9} {:>11} {:>13} {:>9} {:>12}\n",
        "method",
        "frames",
        "bones mean/max %",
        "skating cm/s",
        "floor cm",
        "traj cm/fr",
        "vs baseline cm",
        "MSE/h²",
        "jerk cm/s³"
    );
    for (method, m) in rows {
        out.push_str(&format!(
            "  {:<12} {:>7} {:>7.3} / {:>6.2} {:>13.2} {:>9.4} {:>11.3} {:>13.2} {:>9.5} {:>12.0}\n",
            method,
            m.frames,
            m.bone_error_mean_percent,
            m.bone_error_max_percent,
            m.foot_skating_cm_per_s,
            m.floor_penetration_cm,
            m.trajectory_error_cm_per_frame,
            m.position_error_cm.unwrap_or(0.0),
            m.position_mse_over_height2.unwrap_or(0.0),
            m.jerk_cm_per_s3
        ));
    }
    out
}

pub(crate) fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let ratios = args.body.ratios()?;
    choose_map(&args.map)?;
    let trained = args.network.load()?;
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
            trained.as_ref(),
            &args.network.optimizer,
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
    let described: Vec<_> = METHODS
        .iter()
        .take(total.len())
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
            "model": args.network.model.as_ref().map(|p| p.display().to_string()),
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
        for (method, what) in METHODS.iter().take(total.len()) {
            out.push_str(&format!("  {method}: {what}\n"));
        }
        out.push_str("  measured on canonical joint positions at 60 fps; contacts are the source's; traj against the source's root velocity times the leg ratio\n");
        for (path, error) in &failures {
            out.push_str(&format!("  skipped {path}: {error}\n"));
        }
        out
    };
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}
