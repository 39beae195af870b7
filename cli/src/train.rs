//! `train`: the paper's network on a prepared dataset, checkpoint after every epoch.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::Dataset;
use mocap_nn::{
    AdamConfig, Checkpoint, FeatureStats, LossWeights, Losses, Model, ModelConfig, Trainer,
    Windows, evaluate,
};
use ndarray::{Array2, Array3};
use serde_json::json;

use crate::output::{print_result, write_output};

/// Arguments of `train`.
#[derive(Debug, clap::Args)]
pub(crate) struct TrainArgs {
    /// A dataset folder written by `prepare`.
    dataset: PathBuf,
    /// The checkpoint to write (`.safetensors`), after every epoch.
    #[arg(long)]
    out: PathBuf,
    /// Epochs to train (in all, counting those of a resumed run).
    #[arg(long, default_value_t = 10)]
    epochs: usize,
    /// Windows per batch.
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-4)]
    lr: f64,
    /// Seed of the initial weights and of the shuffles.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Channels of the three encoder layers (the paper: 64,128,256); smaller is faster.
    #[arg(long, value_delimiter = ',', default_values_t = [64, 128, 256])]
    widths: Vec<usize>,
    /// Convolution kernel length (odd).
    #[arg(long, default_value_t = 7)]
    kernel: usize,
    /// Continue the run saved in this checkpoint (weights, Adam, position in the epoch).
    #[arg(long, value_name = "CHECKPOINT")]
    resume: Option<PathBuf>,
    /// Use at most this many training windows (a quick run); all by default.
    #[arg(long)]
    max_windows: Option<usize>,
    /// The loss curve as CSV; by default next to the checkpoint (`<out>.loss.csv`).
    #[arg(long, value_name = "CSV")]
    loss_csv: Option<PathBuf>,
    /// Replace the output if it exists.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// Rows of one split, standardized by the dataset's statistics.
pub(crate) struct Split {
    pub(crate) x: Array3<f32>,
    pub(crate) y: Array3<f32>,
    pub(crate) z: Array2<f32>,
}

impl Split {
    pub(crate) fn windows(&self) -> Windows<'_> {
        Windows {
            x: self.x.view(),
            y: self.y.view(),
            z: self.z.view(),
        }
    }
}

/// The training and validation rows, standardized; consumes the dataset so that each raw
/// array is freed as soon as its standardized copies exist (Bandai's X and Y are 4.3 GB each).
pub(crate) fn split(data: Dataset, limit: Option<usize>) -> (Split, Split) {
    let rows = |validation: bool, limit: Option<usize>| -> Vec<usize> {
        (0..data.rows)
            .filter(|&r| data.validation[r] == validation)
            .take(limit.unwrap_or(usize::MAX))
            .collect()
    };
    let training_rows = rows(false, limit);
    let validation_rows = rows(true, limit.map(|n| n.div_ceil(9)));
    let (frames, channels) = (data.window, data.channels);
    let standardize = |source: &[f32], rows: &[usize], mean: &[f32], std: &[f32]| {
        let mut out = Array3::<f32>::zeros((rows.len(), frames, channels));
        for (i, &r) in rows.iter().enumerate() {
            let block = &source[r * frames * channels..(r + 1) * frames * channels];
            for (t, frame) in block.chunks_exact(channels).enumerate() {
                for c in 0..channels {
                    out[(i, t, c)] = (frame[c] - mean[c]) / std[c];
                }
            }
        }
        out
    };
    let ratios =
        |rows: &[usize]| Array2::from_shape_fn((rows.len(), 5), |(i, k)| data.z[rows[i] * 5 + k]);
    let (train_z, validation_z) = (ratios(&training_rows), ratios(&validation_rows));
    let Dataset {
        x,
        y,
        x_mean,
        x_std,
        y_mean,
        y_std,
        ..
    } = data;
    let (train_x, validation_x) = (
        standardize(&x, &training_rows, &x_mean, &x_std),
        standardize(&x, &validation_rows, &x_mean, &x_std),
    );
    drop(x);
    let (train_y, validation_y) = (
        standardize(&y, &training_rows, &y_mean, &y_std),
        standardize(&y, &validation_rows, &y_mean, &y_std),
    );
    (
        Split {
            x: train_x,
            y: train_y,
            z: train_z,
        },
        Split {
            x: validation_x,
            y: validation_y,
            z: validation_z,
        },
    )
}

/// The statistics a model trained on `data` keeps: its standardization.
pub(crate) fn feature_stats(data: &Dataset) -> FeatureStats {
    FeatureStats {
        x_mean: data.x_mean.clone(),
        x_std: data.x_std.clone(),
        y_mean: data.y_mean.clone(),
        y_std: data.y_std.clone(),
    }
}

/// The paper's architecture at these widths for `data`'s windows (5 ratios).
pub(crate) fn model_config(data: &Dataset, widths: [usize; 3], kernel: usize) -> ModelConfig {
    ModelConfig {
        frames: data.window,
        channels: data.channels,
        ratios: 5,
        widths,
        kernel,
    }
}

fn csv_line(epoch: usize, step: u64, train: &Losses, validation: &Losses, seconds: f64) -> String {
    format!(
        "{epoch},{step},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{seconds:.1}\n",
        train.total,
        train.reconstruction,
        train.smoothness,
        validation.total,
        validation.reconstruction,
        validation.smoothness
    )
}

const CSV_HEADER: &str = "epoch,step,train_loss,train_reconstruction,train_smoothness,validation_loss,validation_reconstruction,validation_smoothness,seconds\n";

fn default_csv(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".loss.csv");
    out.with_file_name(name)
}

pub(crate) fn run(args: &TrainArgs) -> anyhow::Result<ExitCode> {
    let resuming_in_place = args.resume.as_deref() == Some(args.out.as_path());
    if args.out.exists() && !args.force && !resuming_in_place {
        bail!(
            "{} exists; pass --force to replace it (or --resume it)",
            args.out.display()
        );
    }
    if args.widths.len() != 3 {
        bail!("--widths takes three channel counts, as 64,128,256");
    }
    if args.batch == 0 {
        bail!("--batch must be at least 1");
    }
    let start = Instant::now();
    let data = Dataset::read(&args.dataset)
        .with_context(|| format!("reading the dataset {}", args.dataset.display()))?;
    let stats = feature_stats(&data);
    let (mut trainer, resumed) = match &args.resume {
        Some(path) => {
            let checkpoint = Checkpoint::load(path)?;
            if checkpoint.stats.as_ref() != Some(&stats) {
                bail!(
                    "{} was trained on other data (its feature statistics differ from {})",
                    path.display(),
                    args.dataset.display()
                );
            }
            let (mut trainer, _) = checkpoint.into_trainer().map_err(anyhow::Error::msg)?;
            trainer.adam.config.learning_rate = args.lr;
            (trainer, true)
        }
        None => {
            let config = model_config(
                &data,
                [args.widths[0], args.widths[1], args.widths[2]],
                args.kernel,
            );
            config.check().map_err(anyhow::Error::msg)?;
            let model = Model::new(config, args.seed);
            let adam = AdamConfig {
                learning_rate: args.lr,
                ..AdamConfig::default()
            };
            (
                Trainer::new(model, adam, args.seed, args.batch, LossWeights::default()),
                false,
            )
        }
    };
    let (training, validation) = split(data, args.max_windows);
    if training.x.is_empty() {
        bail!("{} has no training windows", args.dataset.display());
    }
    let csv_path = args
        .loss_csv
        .clone()
        .unwrap_or_else(|| default_csv(&args.out));
    let mut csv = match std::fs::read_to_string(&csv_path) {
        Ok(text) if resumed => text,
        _ => CSV_HEADER.to_string(),
    };
    eprintln!(
        "training {} parameters on {} windows ({} for validation), batch {}, learning rate {}, from epoch {}",
        trainer.model.params.count(),
        training.x.dim().0,
        validation.x.dim().0,
        trainer.state.batch_size,
        trainer.adam.config.learning_rate,
        trainer.state.epoch + 1
    );
    let mut last = (Losses::default(), Losses::default());
    while trainer.state.epoch < args.epochs {
        let epoch = trainer.state.epoch + 1;
        let batches = training.x.dim().0.div_ceil(trainer.state.batch_size);
        let bar = ProgressBar::new(batches as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "epoch {prefix} [{bar:30}] {pos}/{len} batches, {msg}, {elapsed_precise} (eta {eta})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix(format!("{epoch}/{}", args.epochs));
        bar.set_position(trainer.state.batch_in_epoch as u64);
        let epoch_start = Instant::now();
        let mut windows = 0usize;
        let (train_loss, _) = trainer.train_epoch(&training.windows(), |report| {
            windows += report.windows;
            let rate = windows as f64 / epoch_start.elapsed().as_secs_f64();
            bar.set_position(report.batch as u64);
            bar.set_message(format!(
                "loss {:.4}, {rate:.0} windows/s",
                report.losses.total
            ));
            ControlFlow::Continue(())
        });
        bar.finish_and_clear();
        let validation_loss = if validation.x.is_empty() {
            Losses::default()
        } else {
            evaluate(
                &trainer.model,
                &validation.windows(),
                trainer.state.batch_size,
                trainer.state.loss_weights,
            )
        };
        Checkpoint::save_trainer(&trainer, Some(&stats), &args.out)
            .with_context(|| format!("saving the checkpoint {}", args.out.display()))?;
        let seconds = start.elapsed().as_secs_f64();
        csv.push_str(&csv_line(
            epoch,
            trainer.state.global_step,
            &train_loss,
            &validation_loss,
            seconds,
        ));
        write_output(&csv_path, csv.as_bytes(), true)?;
        eprintln!(
            "epoch {epoch}: training loss {:.5}, validation loss {:.5}, {:.0} windows/s; saved {}",
            train_loss.total,
            validation_loss.total,
            windows as f64 / epoch_start.elapsed().as_secs_f64(),
            args.out.display()
        );
        last = (train_loss, validation_loss);
    }
    let report = json!({
        "checkpoint": args.out.display().to_string(),
        "loss_csv": csv_path.display().to_string(),
        "parameters": trainer.model.params.count(),
        "config": trainer.model.config,
        "epochs": trainer.state.epoch,
        "steps": trainer.state.global_step,
        "training_windows": training.x.dim().0,
        "validation_windows": validation.x.dim().0,
        "training_loss": last.0,
        "validation_loss": last.1,
        "seconds": start.elapsed().as_secs_f64(),
    });
    let text = if args.json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        format!(
            "{}: {} epochs, {} steps; last training loss {:.5}, validation loss {:.5}; loss curve {}\n",
            args.out.display(),
            trainer.state.epoch,
            trainer.state.global_step,
            last.0.total,
            last.1.total,
            csv_path.display()
        )
    };
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}
