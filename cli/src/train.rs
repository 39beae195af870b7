//! `train`: the paper's network on a prepared dataset, checkpoint after every epoch.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_nn::{
    AdamConfig, Checkpoint, Corruption, CosineSchedule, LossWeights, Losses, Model, Trainer,
    WindowSource,
};
use mocap_pipeline::{
    LOSS_CSV_HEADER, ValidationLosses, check_leave_out, curve_in_current_columns, feature_stats,
    input_noise, loss_csv_line, model_config, open_datasets, split, validate,
};
use serde_json::json;

use crate::output::{print_result, write_output};

/// Arguments of `train`.
#[derive(Debug, clap::Args)]
pub(crate) struct TrainArgs {
    /// Dataset folders written by `prepare` (several: the shards of `prepare --shard`, or
    /// corpora to train on together; their statistics are pooled).
    #[arg(required = true, num_args = 1..)]
    datasets: Vec<PathBuf>,
    /// The checkpoint to write (`.safetensors`), after every epoch.
    #[arg(long)]
    out: PathBuf,
    /// Epochs to train (in all, counting those of a resumed run).
    #[arg(long, default_value_t = 10)]
    epochs: usize,
    /// Windows per batch.
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// Adam's learning rate (at the first step, with --lr-end).
    #[arg(long, default_value_t = 1e-4)]
    lr: f64,
    /// Lower the learning rate from --lr to this by the last step of --epochs, along half a
    /// cosine; constant without it.
    #[arg(long, value_name = "LR")]
    lr_end: Option<f64>,
    /// Denoising: at every training step, each window's inputs get Gaussian noise on every
    /// joint position, of RMS length up to this (cm; each window draws its share, uniform in
    /// 0 to 1), as `eval --jitter` corrupts a source; the root velocities get the noise such
    /// positions give them. The targets stay clean; validation is not corrupted.
    #[arg(long, value_name = "CM", default_value_t = 0.0)]
    noise_cm: f64,
    /// Denoising: the chance that a frame of the inputs repeats the one before (a capture
    /// hiccup).
    #[arg(long, value_name = "P", default_value_t = 0.0)]
    hold: f64,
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
    /// Leave out every window whose clip's path contains this text, from training and from
    /// validation (repeatable): to train on some of a prepared set's actions, as a study of
    /// what more actions buy, without preparing it again.
    #[arg(long, value_name = "TEXT")]
    leave_out: Vec<String>,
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
    let noise_ok = args.noise_cm >= 0.0 && args.noise_cm.is_finite();
    if !(noise_ok && (0.0..1.0).contains(&args.hold)) {
        bail!("--noise-cm must be at least 0 and --hold between 0 and 1");
    }
    if args
        .lr_end
        .is_some_and(|end| !(end > 0.0 && end <= args.lr))
    {
        bail!("--lr-end must be positive and at most --lr");
    }
    let start = Instant::now();
    let datasets = open_datasets(&args.datasets).context("reading the datasets")?;
    let stats = feature_stats(&datasets)?;
    let named = args
        .datasets
        .iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let (mut trainer, resumed) = match &args.resume {
        Some(path) => {
            let checkpoint = Checkpoint::load(path)?;
            if checkpoint.stats.as_ref() != Some(&stats) {
                bail!(
                    "{} was trained on other data (its feature statistics differ from {named})",
                    path.display(),
                );
            }
            let (mut trainer, _) = checkpoint.into_trainer().map_err(anyhow::Error::msg)?;
            trainer.adam.config.learning_rate = args.lr;
            (trainer, true)
        }
        None => {
            let config = model_config(
                &datasets[0],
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
    check_leave_out(&datasets, &args.leave_out)?;
    let split = split(&datasets, &stats, args.max_windows, &args.leave_out);
    let training = &split.training;
    if training.len() == 0 {
        bail!("{named}: no training windows");
    }
    trainer.state.corruption = (args.noise_cm > 0.0 || args.hold > 0.0).then(|| Corruption {
        noise: input_noise(&stats, args.noise_cm),
        hold: args.hold,
    });
    trainer.state.schedule = args.lr_end.map(|end| CosineSchedule {
        start: args.lr,
        end,
        steps: (args.epochs * training.len().div_ceil(trainer.state.batch_size)) as u64,
    });
    let csv_path = args
        .loss_csv
        .clone()
        .unwrap_or_else(|| default_csv(&args.out));
    let mut csv = match std::fs::read_to_string(&csv_path) {
        Ok(text) if resumed => curve_in_current_columns(text),
        _ => LOSS_CSV_HEADER.to_string(),
    };
    eprintln!(
        "training {} parameters on {} windows ({} for validation: {} of actions held out, {} \
         of the actions trained on), batch {}, learning rate {}, from epoch {}",
        trainer.model.params.count(),
        training.len(),
        split.validation_len(),
        split.held_out.len(),
        split.other.len(),
        trainer.state.batch_size,
        trainer.adam.config.learning_rate,
        trainer.state.epoch + 1
    );
    let mut last = (Losses::default(), ValidationLosses::default());
    while trainer.state.epoch < args.epochs {
        let epoch = trainer.state.epoch + 1;
        let batches = training.len().div_ceil(trainer.state.batch_size);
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
        let train_loss = trainer.train_epoch(training, |report| {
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
        let train_loss = match train_loss {
            Ok((loss, _)) => loss,
            Err(error) => {
                // Keep the steps taken: the run resumes from here once the data reads.
                Checkpoint::save_trainer(&trainer, Some(&stats), &args.out)
                    .with_context(|| format!("saving the checkpoint {}", args.out.display()))?;
                bail!(
                    "reading a batch of {named}: {error}; the run so far is saved in {} (go on \
                     with --resume {})",
                    args.out.display(),
                    args.out.display()
                );
            }
        };
        let validation_loss = validate(
            &trainer.model,
            &split,
            trainer.state.batch_size,
            trainer.state.loss_weights,
        )
        .with_context(|| format!("reading the validation rows of {named}"))?;
        Checkpoint::save_trainer(&trainer, Some(&stats), &args.out)
            .with_context(|| format!("saving the checkpoint {}", args.out.display()))?;
        let seconds = start.elapsed().as_secs_f64();
        csv.push_str(&loss_csv_line(
            epoch,
            trainer.state.global_step,
            &train_loss,
            &validation_loss,
            seconds,
        ));
        write_output(&csv_path, csv.as_bytes(), true)?;
        let groups = match (validation_loss.held_out, validation_loss.other) {
            (Some(h), Some(o)) => format!(
                " (actions held out {:.5}, actions trained on {:.5})",
                h.total, o.total
            ),
            _ => String::new(),
        };
        eprintln!(
            "epoch {epoch}: training loss {:.5}, validation loss {:.5}{groups}, {:.0} windows/s; saved {}",
            train_loss.total,
            validation_loss.pooled.total,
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
        "training_windows": training.len(),
        "left_out": args.leave_out,
        "validation_windows": split.validation_len(),
        "training_loss": last.0,
        "validation_loss": last.1.pooled,
        "validation_held_out": {
            "windows": split.held_out.len(),
            "loss": last.1.held_out,
        },
        "validation_other": {
            "windows": split.other.len(),
            "loss": last.1.other,
        },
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
            last.1.pooled.total,
            csv_path.display()
        )
    };
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}
