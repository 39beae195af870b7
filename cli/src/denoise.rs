//! `train-denoiser`: the learned denoiser of capture ([`mocap_nn::Denoiser`]) solves its
//! filters (and with `--layers` trains a deep branch) on the normalized sources of a prepared
//! dataset; [`mocap_pipeline::denoise_positions`] runs it on a clip.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::filter::EVAL_CUTOFF_HZ;
use mocap_dataset::pooled_statistics;
use mocap_nn::{AdamConfig, CosineSchedule, Denoiser, DenoiserConfig, DenoiserTraining};
use mocap_pipeline::{
    DenoiserValidation, JOINT_CHANNELS, denoiser_epoch, fit_denoiser_filters, joint_windows,
    open_datasets, validate_denoiser,
};
use serde_json::json;

use crate::output::print_result;

/// Gaussian smoothing of this many frames halves a signal's amplitude at 6 Hz (60 fps):
/// exp(-2 pi² sigma² f²) = 1/2 at f = 0.1 cycles a frame, as `eval`'s filter does there.
const START_SIGMA_FRAMES: f64 = 1.874;

/// The default `--levels`.
const BANK_LEVELS_CM: [f64; 12] = [
    0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2,
];

/// Where `train-denoiser` starts (`--start`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Start {
    Fit,
    Gaussian,
    Zero,
}

/// Arguments of `train-denoiser`.
#[derive(Debug, clap::Args)]
pub(crate) struct TrainDenoiserArgs {
    /// Dataset folders written by `prepare`: the denoiser learns from their normalized
    /// sources (X), each window once; the bodies' rows are not read.
    #[arg(required = true, num_args = 1..)]
    datasets: Vec<PathBuf>,
    /// The denoiser to write (`.safetensors`), after every epoch.
    #[arg(long)]
    out: PathBuf,
    /// Passes over the training windows, each with fresh noise, where there is a deep branch
    /// to train (`--layers`); the solved filters alone need none.
    #[arg(long, default_value_t = 10)]
    epochs: usize,
    /// Windows per batch.
    #[arg(long, default_value_t = 16)]
    batch: usize,
    /// Adam's learning rate at the first step.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// The learning rate at the last step, reached along half a cosine.
    #[arg(long, default_value_t = 1e-5)]
    lr_end: f64,
    /// Each window's noise is Gaussian on every joint of RMS length drawn evenly from 0 to
    /// this (cm), as `eval --jitter` corrupts a source.
    #[arg(long, value_name = "CM", default_value_t = 2.0)]
    noise_max_cm: f64,
    /// Kernel of the linear branch (frames, odd).
    #[arg(long, default_value_t = 17)]
    linear_kernel: usize,
    /// Convolutions of the deep branch. 0, the default: the bank of solved filters alone,
    /// nothing to train. Three (at `--width 64`) stood nearer the clean motion than the bank
    /// alone on Bandai's actions trained on, but further on its held-out runs and on CMU
    /// clips: it learnt the training set's motion (ARCHITECTURE.md, mocap-nn).
    #[arg(long, default_value_t = 0)]
    layers: usize,
    /// Channels between the deep branch's convolutions.
    #[arg(long, default_value_t = 64)]
    width: usize,
    /// Kernel of the deep branch (frames, odd).
    #[arg(long, default_value_t = 9)]
    kernel: usize,
    /// Leave the window's estimated noise level out of the deep branch's input (by default
    /// it reads it, so that it can leave clean capture alone).
    #[arg(long)]
    no_noise_input: bool,
    /// Noise levels (cm per coordinate, ascending) of the bank of linear filters, each
    /// solved for its level; each 2 s of a clip is filtered by the blend of two neighbours
    /// (or of the lightest and none) of least estimated error. The default spans clean
    /// capture (whose own motion reads 0.001 to 0.085) to the 2 cm per joint trained on
    /// (1.15 per coordinate).
    #[arg(long, value_delimiter = ',', default_values_t = BANK_LEVELS_CM)]
    levels: Vec<f64>,
    /// The deep branch reads the standardized joints as they are, instead of less their
    /// mean over the linear kernel's frames (which keeps it from learning the training
    /// set's poses).
    #[arg(long)]
    absolute_input: bool,
    /// One linear filter for every noise level instead of the bank (the filter for the
    /// mean noise trained on; with `--start gaussian` or `zero` it trains with the rest).
    #[arg(long)]
    one_filter: bool,
    /// Where training starts: `fit`, the linear branch solved by least squares on the
    /// training windows under the noise trained on (the best multi-channel linear filter of
    /// its kernel; the deep branch then learns what it leaves); `gaussian`, the linear branch
    /// a Gaussian smoothing that halves the amplitude at 6 Hz as `eval`'s filter does;
    /// `zero`, the denoiser returning its input.
    #[arg(long, value_enum, default_value_t = Start::Fit)]
    start: Start,
    /// Use at most this many training windows (a quick run); all by default.
    #[arg(long)]
    max_windows: Option<usize>,
    /// Seed of the weights, the shuffles and the noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Replace the output if it exists.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// A line for the progress bar or the log: the three distances of a validation.
fn describe(validation: Option<&DenoiserValidation>) -> String {
    match validation {
        None => "no validation windows".into(),
        Some(v) => format!(
            "validation at 1 cm: noisy {:.3} cm, low-passed at {EVAL_CUTOFF_HZ} Hz {:.3}, denoised {:.3}",
            v.noisy_cm, v.low_pass_cm, v.denoised_cm
        ),
    }
}

pub(crate) fn run(args: &TrainDenoiserArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    if args.out.exists() && !args.force {
        bail!("{} exists; pass --force to replace it", args.out.display());
    }
    if !(args.noise_max_cm > 0.0 && args.noise_max_cm.is_finite()) {
        bail!("--noise-max-cm must be a size in cm above 0");
    }
    if !(args.lr > 0.0 && args.lr_end > 0.0 && args.lr_end <= args.lr) {
        bail!("--lr and --lr-end must be above 0, --lr-end at most --lr");
    }
    if args.batch == 0 || args.epochs == 0 {
        bail!("--batch and --epochs must be at least 1");
    }
    let config = DenoiserConfig {
        channels: JOINT_CHANNELS.len(),
        linear_kernel: args.linear_kernel,
        layers: args.layers,
        width: args.width,
        kernel: args.kernel,
        noise_input: !args.no_noise_input,
        detrend: !args.absolute_input,
        levels: if args.one_filter || args.start != Start::Fit {
            Vec::new()
        } else {
            args.levels.clone()
        },
    };
    config.check().map_err(anyhow::Error::msg)?;
    let datasets = open_datasets(&args.datasets).context("reading the datasets")?;
    let stats = pooled_statistics(&datasets)?;
    let (training, validation) =
        joint_windows(&datasets, args.max_windows).context("reading the training windows")?;
    if training.real.is_empty() {
        bail!("no training windows in {:?}", args.datasets);
    }
    let mut model = Denoiser::new(
        config,
        stats.x_mean[JOINT_CHANNELS].to_vec(),
        stats.x_std[JOINT_CHANNELS].to_vec(),
        args.seed,
    );
    match args.start {
        Start::Zero => {}
        Start::Gaussian => model = model.starting_as_gaussian(START_SIGMA_FRAMES),
        Start::Fit => fit_denoiser_filters(&mut model, &training, args.noise_max_cm)?,
    }
    let adam = AdamConfig {
        learning_rate: args.lr,
        ..AdamConfig::default()
    };
    let validation_seed = args.seed ^ 0x05EE_D0F7_A11D;
    let start = validate_denoiser(&model, &validation, 1.0, validation_seed);
    if !args.json {
        eprintln!("before training: {}", describe(start.as_ref()));
    }
    let mut last_validation = start;
    let mut curve = vec![json!({"epoch": 0, "seconds": 0.0, "validation_1cm": start})];
    let mut run = DenoiserTraining::new(model, adam, args.noise_max_cm, args.seed);
    // A solved linear branch stays solved; the deep branch learns what it leaves.
    run.freeze_linear = args.start == Start::Fit;
    // The solved filters alone have nothing left to train.
    let epochs = if args.layers == 0 && args.start == Start::Fit {
        0
    } else {
        args.epochs
    };
    let batches_per_epoch = training.real.len().div_ceil(args.batch);
    let bar = if args.json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new((batches_per_epoch * epochs) as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "training the denoiser [{bar:30}] {pos}/{len} steps, {elapsed_precise} (eta {eta}) {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    // The file keeps the run and its curve so far; written after the fit and every epoch.
    let save = |model: &Denoiser<f32>, epochs: usize, curve: &[serde_json::Value]| {
        let note = json!({
            "datasets": args.datasets,
            "windows": training.real.len(),
            "epochs": epochs,
            "batch": args.batch,
            "lr": args.lr,
            "lr_end": args.lr_end,
            "noise_max_cm": args.noise_max_cm,
            "seed": args.seed,
            "curve": curve,
        });
        model
            .save(&args.out, &note.to_string())
            .with_context(|| format!("writing {}", args.out.display()))
    };
    if epochs == 0 {
        save(&run.model, 0, &curve)?;
    }
    let schedule = CosineSchedule {
        start: args.lr,
        end: args.lr_end,
        steps: (batches_per_epoch * epochs) as u64,
    };
    for epoch in 0..epochs {
        let loss = denoiser_epoch(
            &mut run,
            &training,
            args.batch,
            &schedule,
            args.seed,
            epoch,
            &mut || bar.inc(1),
        );
        let validated = validate_denoiser(&run.model, &validation, 1.0, validation_seed);
        bar.set_message(format!(
            "epoch {}: {}",
            epoch + 1,
            describe(validated.as_ref())
        ));
        last_validation = validated;
        curve.push(json!({
            "epoch": epoch + 1,
            "seconds": started.elapsed().as_secs_f64(),
            "training_mse_cm2": loss,
            "validation_1cm": validated,
        }));
        save(&run.model, epoch + 1, &curve)?;
    }
    bar.finish_and_clear();
    let last = curve.last().cloned().unwrap_or_default();
    let summary = json!({
        "out": args.out,
        "parameters": run.model.params.count(),
        "training_windows": training.real.len(),
        "validation_windows": validation.real.len(),
        "seconds": started.elapsed().as_secs_f64(),
        "start": curve[0],
        "last_epoch": last,
    });
    let text = if args.json {
        serde_json::to_string_pretty(&summary)? + "\n"
    } else {
        format!(
            "wrote {}: {} parameters, {} epochs of {} windows in {:.0} s\n{} ({} windows)\n",
            args.out.display(),
            run.model.params.count(),
            epochs,
            training.real.len(),
            started.elapsed().as_secs_f64(),
            describe(last_validation.as_ref()),
            validation.real.len(),
        )
    };
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}
