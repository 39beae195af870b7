//! `eval`: the measures of SPEC.md for every method the inputs allow, side by side
//! ([`mocap_pipeline::evaluate_clip`]), per clip and overall.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::collect_clips;
use mocap_dataset::filter::EVAL_CUTOFF_HZ;
use mocap_dataset::measures::Measures;
use mocap_pipeline::{
    EvalNoise, Evaluator, ROWS, check_cutoff, evaluate_clip, network_share, overall, table,
};
use serde_json::json;

use crate::clip::{choose_map, load_clip};
use crate::model::MethodArgs;
use crate::output::print_result;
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
    let evaluator = Evaluator::new(
        &loaded.config,
        loaded.model.as_ref(),
        loaded.denoiser.as_ref(),
    );
    let noise = EvalNoise {
        cm: args.jitter,
        band_hz: args.jitter_hz,
        seed: args.seed,
        filter_hz: args.filter_hz,
    };
    let paths = collect_clips(&args.inputs).context("finding the clips")?;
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
        let name = path.display().to_string();
        let evaluated = load_clip(path, &args.map).and_then(|clip| {
            evaluate_clip(&clip.mapped, &name, &ratios, &evaluator, &noise)
                .with_context(|| name.clone())
        });
        match evaluated {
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
    let described: Vec<_> = ROWS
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
        for (method, what) in ROWS.iter().filter(|(m, _)| present(m)) {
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
