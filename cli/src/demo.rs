//! `demo`: the whole pipeline on a motion the project makes itself, in under a minute.
//!
//! A synthetic walk of the reference body (labelled so) -> a dataset of its windows on the 27
//! training bodies -> a small network trained on it for a few seconds (or a model you give)
//! -> the walk retargeted to three bodies by the baseline and by the network with the
//! kinematic optimizer -> a GIF, an HTML page and the eval table.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::{
    DatasetConfig, DatasetWriter, prepare_clip, retarget_baseline, retarget_positions_onto,
};
use mocap_ik::{fit_body, fitting_ik};
use mocap_nn::Checkpoint;
use mocap_pipeline::{
    ROWS, SmallModel, Stages, TrainedModel, cleaned_baseline, jittered, measure_stages,
    open_datasets, predict, table, train_small_model,
};
use mocap_skeleton::{Body, JOINT_COUNT, JointMap, Ratios, symmetric_ratios, synthetic_walk};
use serde_json::json;

use crate::model::{MethodArgs, window_bar};
use crate::output::{print_result, write_output};
use crate::render::{Drawing, render_files};

/// Arguments of `demo`.
#[derive(Debug, clap::Args)]
pub(crate) struct DemoArgs {
    /// Folder for everything the demo writes.
    #[arg(long, default_value = "target/demo")]
    out: PathBuf,
    /// A trained network to use instead of training a small one on the synthetic walk.
    #[arg(long, value_name = "CHECKPOINT")]
    model: Option<PathBuf>,
    /// Seconds of synthetic walk.
    #[arg(long, default_value_t = 8.0)]
    seconds: f64,
    /// Training epochs of the small network.
    #[arg(long, default_value_t = 60)]
    epochs: usize,
    /// The network-guided pipeline's configuration (TOML, as `retarget --config` reads it).
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Iterations of the kinematic optimizer per window.
    #[arg(long)]
    iterations: Option<u64>,
    /// A learned denoiser (`train-denoiser`): it guides the jittered walk and gets its
    /// `denoised` row.
    #[arg(long, value_name = "DENOISER")]
    denoiser: Option<PathBuf>,
    /// Replace what an earlier demo wrote.
    #[arg(long)]
    force: bool,
}

/// The three bodies: long legs and short arms, short legs and long arms, a long spine.
const BODIES: [(&str, [f64; 3]); 3] = [
    ("long-legs-short-arms", [0.8, 1.3, 1.0]),
    ("short-legs-long-arms", [1.3, 0.8, 1.0]),
    ("long-spine", [1.0, 1.0, 1.5]),
];

/// The capture noise of the demo's jittered walk: each joint moved by 1 cm RMS.
const DEMO_JITTER_CM: f64 = 1.0;

fn step(what: &str, start: &Instant) {
    eprintln!("[{:5.1} s] {what}", start.elapsed().as_secs_f64());
}

/// Trains a small network on the dataset for a few seconds: a toy, enough to show the path.
/// Its inputs are denoised at the demo's own jitter, so that the network has seen noise like
/// the jittered walk's.
fn train_small(
    dataset: &std::path::Path,
    epochs: usize,
    out: &std::path::Path,
) -> anyhow::Result<TrainedModel> {
    let datasets = open_datasets(&[dataset.to_path_buf()])?;
    let bar = ProgressBar::new(epochs as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "training [{bar:30}] {pos}/{len} epochs, {msg}, {elapsed_precise}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let SmallModel {
        trainer,
        stats,
        loss,
        windows,
    } = train_small_model(&datasets, epochs, DEMO_JITTER_CM, &mut |loss| {
        bar.set_message(format!("loss {:.4}", loss.total));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    eprintln!(
        "  small network ({} parameters) trained {epochs} epochs on {windows} windows: loss {:.4}",
        trainer.model.params.count(),
        loss.total
    );
    Checkpoint::save_trainer(&trainer, Some(&stats), out)?;
    Ok(TrainedModel {
        model: trainer.model,
        stats,
    })
}

pub(crate) fn run(args: &DemoArgs) -> anyhow::Result<ExitCode> {
    let start = Instant::now();
    let out = &args.out;
    if out.join("synthetic-walk.bvh").exists() && !args.force {
        bail!(
            "{} holds an earlier demo; pass --force to replace it",
            out.display()
        );
    }
    if args.seconds < 4.0 {
        bail!("--seconds must be at least 4, one training window");
    }
    // The model is the demo's own (or `--model`'s): read below, not by the method flags.
    let loaded = MethodArgs {
        method: Some(mocap_pipeline::Method::NetworkGuided),
        model: None,
        denoiser: args.denoiser.clone(),
        config: args.config.clone(),
        iterations: args.iterations,
    }
    .load_without_model()?;
    let (config, denoiser) = (&loaded.config, loaded.denoiser.as_ref());
    // 1. The motion.
    let positions = synthetic_walk(args.seconds);
    let (motion, _) = fit_body(
        &Body::reference(),
        &positions,
        &[1.0; JOINT_COUNT],
        fitting_ik(),
    );
    let source = out.join("synthetic-walk.bvh");
    write_output(&source, motion.to_bvh(1.0).to_text().as_bytes(), true)?;
    step(
        &format!(
            "synthetic walk (procedurally generated, not captured): {} frames at 60 fps -> {}",
            motion.frame_count(),
            source.display()
        ),
        &start,
    );
    let map = JointMap::builtin("canonical").context("the canonical map is built in")?;

    // 2. The model: given, or trained on the walk's windows.
    let trained = match &args.model {
        Some(path) => {
            step(&format!("using the network {}", path.display()), &start);
            TrainedModel::load(path)?
        }
        None => {
            let dataset = out.join("dataset");
            let config = DatasetConfig {
                validation_fraction: 0.0,
                ..DatasetConfig::paper()
            };
            let windows = prepare_clip(&motion, &map, &config)?;
            let mut writer = DatasetWriter::create(&dataset, &config)?;
            writer.add("synthetic-walk", &windows)?;
            let summary = writer.finish(json!({"demo": "synthetic walk"}))?;
            step(
                &format!(
                    "dataset: {} windows (the walk on the 27 training bodies) -> {}",
                    summary.rows,
                    dataset.display()
                ),
                &start,
            );
            let model = train_small(&dataset, args.epochs, &out.join("small-model.safetensors"))?;
            step(
                "trained a small network on the synthetic walk alone (a toy: real models come from `prepare` and `train` on real clips)",
                &start,
            );
            model
        }
    };

    // 3. Retarget to three bodies, baseline and network.
    let mut outputs = vec![source.clone()];
    // Each figure named by its clip and the method that made it.
    let mut labels = vec!["synthetic walk: the source".to_string()];
    let mut evaluations = Vec::new();
    for (name, [arms, legs, spine]) in BODIES {
        let ratios: Ratios = symmetric_ratios(arms, legs, spine);
        let baseline = retarget_baseline(&motion, &map, &ratios)?;
        let base_path = out.join(format!("{name}-baseline.bvh"));
        write_output(
            &base_path,
            baseline.retargeted.motion.to_bvh(1.0).to_text().as_bytes(),
            true,
        )?;
        let body = Body::reference().scaled(&ratios);
        let (bar, progress) = window_bar(true);
        let result = predict(
            &trained, &baseline, &body, config, denoiser, None, &progress,
        )?;
        bar.finish_and_clear();
        let guide_only = result.guide_only(&body, config);
        let refined = result.refined(&body, config);
        let model_path = out.join(format!("{name}.bvh"));
        write_output(
            &model_path,
            result.motion.to_bvh(1.0).to_text().as_bytes(),
            true,
        )?;
        step(
            &format!(
                "{name} (arms {arms}, legs {legs}, spine {spine}): {} (network + optimizer), {} (baseline)",
                model_path.display(),
                base_path.display()
            ),
            &start,
        );
        outputs.push(model_path);
        labels.push(format!("{name}: network-guided"));
        evaluations.push((
            format!("{name} {ratios:?}"),
            measure_stages(&Stages {
                clean: &baseline,
                source: &baseline,
                filtered: None,
                denoised: None,
                paper: None,
                network: Some(&result),
                guide_only: Some(&guide_only),
                refined: Some(&refined),
                ratios: &ratios,
            }),
        ));
    }

    // 3b. The first body again, from the walk with capture noise: the case the paper says the
    // network is for ("fixes the corrupted source motion"), beside the standard filter.
    let (name, [arms, legs, spine]) = BODIES[0];
    let ratios: Ratios = symmetric_ratios(arms, legs, spine);
    let body = Body::reference().scaled(&ratios);
    let clean_positions = map
        .resolve(motion.skeleton())
        .context("the canonical map fits the walk")?
        .motion_positions(&motion);
    let clean = retarget_positions_onto(&clean_positions, &body)?;
    let noisy_positions = jittered(&clean_positions, DEMO_JITTER_CM, 0.0, 0);
    let noisy = retarget_positions_onto(&noisy_positions, &body)?;
    let filtered = cleaned_baseline(&noisy, &body, None)?;
    let denoised = denoiser
        .map(|denoiser| cleaned_baseline(&noisy, &body, Some(denoiser)))
        .transpose()?;
    let cleaned = denoised.as_ref().unwrap_or(&filtered);
    let (bar, progress) = window_bar(true);
    let result = predict(
        &trained,
        &noisy,
        &body,
        config,
        denoiser,
        Some(cleaned),
        &progress,
    )?;
    bar.finish_and_clear();
    let guide_only = result.guide_only(&body, config);
    let refined = result.refined(&body, config);
    let (noisy_base_path, noisy_model_path) = (
        out.join(format!("{name}-jittered-baseline.bvh")),
        out.join(format!("{name}-jittered.bvh")),
    );
    write_output(
        &noisy_base_path,
        noisy.retargeted.motion.to_bvh(1.0).to_text().as_bytes(),
        true,
    )?;
    write_output(
        &noisy_model_path,
        result.motion.to_bvh(1.0).to_text().as_bytes(),
        true,
    )?;
    step(
        &format!(
            "{name} from the walk jittered by {DEMO_JITTER_CM} cm (capture noise, seeded): {} (network + optimizer), {} (baseline)",
            noisy_model_path.display(),
            noisy_base_path.display()
        ),
        &start,
    );
    outputs.extend([noisy_base_path, noisy_model_path]);
    labels.extend([
        "jittered walk: baseline".to_string(),
        "jittered walk: network-guided".to_string(),
    ]);
    evaluations.push((
        format!("{name} {ratios:?}, the source jittered by {DEMO_JITTER_CM} cm"),
        measure_stages(&Stages {
            clean: &clean,
            source: &noisy,
            filtered: Some(&filtered),
            denoised: denoised.as_ref(),
            paper: None,
            network: Some(&result),
            guide_only: Some(&guide_only),
            refined: Some(&refined),
            ratios: &ratios,
        }),
    ));

    // 4. Pictures.
    let (gif, html) = (out.join("demo.gif"), out.join("demo.html"));
    let drawing = Drawing {
        map: "guess",
        fps: 30,
        seconds: args.seconds,
        trace: "RightHand",
        labels: &labels,
    };
    render_files(&outputs, &[gif.clone(), html.clone()], &drawing, true)?;
    step(
        &format!(
            "rendered the walk and the three bodies: {} and {}",
            gif.display(),
            html.display()
        ),
        &start,
    );

    // 5. The table.
    let mut text =
        String::from("synthetic walk (procedurally generated), retargeted to three bodies:\n");
    for (title, evaluation) in &evaluations {
        text.push_str(&table(title, evaluation));
    }
    let shown = |method: &str| {
        evaluations
            .iter()
            .any(|(_, rows)| rows.iter().any(|(m, _)| *m == method))
    };
    for (method, what) in ROWS.iter().filter(|(m, _)| shown(m)) {
        text.push_str(&format!("  {method}: {what}\n"));
    }
    text.push_str(&format!(
        "open {} in a browser (drag to orbit), or look at {}; the BVH files open in Blender. {:.1} s in all.\n",
        html.display(),
        gif.display(),
        start.elapsed().as_secs_f64()
    ));
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}
