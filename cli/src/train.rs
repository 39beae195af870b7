//! `train`: the paper's network on a prepared dataset, checkpoint after every epoch.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::{Dataset, pooled_statistics};
use mocap_nn::{
    AdamConfig, Batch, Checkpoint, Corruption, CosineSchedule, FeatureStats, LossWeights, Losses,
    Model, ModelConfig, Trainer, WindowSource, evaluate,
};
use ndarray::{Array2, Array3};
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

/// The rows of one split of one or more datasets, read from disk a batch at a time and
/// standardized by the statistics the model keeps: memory holds a batch, not the dataset.
pub(crate) struct StreamedRows<'a> {
    datasets: &'a [Dataset],
    /// (dataset, row) of each window of the split.
    rows: Vec<(u32, u32)>,
    stats: FeatureStats,
}

impl WindowSource for StreamedRows<'_> {
    fn len(&self) -> usize {
        self.rows.len()
    }

    fn batch(&self, indices: &[usize]) -> std::io::Result<Batch> {
        let first = &self.datasets[0];
        let (frames, channels) = (first.window, first.channels);
        let mut x = Array3::<f32>::zeros((indices.len(), frames, channels));
        let mut y = Array3::<f32>::zeros((indices.len(), frames, channels));
        let mut z = Array2::<f32>::zeros((indices.len(), 5));
        let mut real_frames = Vec::with_capacity(indices.len());
        let mut buffer = vec![0f32; frames * channels];
        let io = |e: mocap_dataset::DatasetError| std::io::Error::other(e.to_string());
        let standardize = |out: &mut [f32], values: &[f32], mean: &[f32], std: &[f32]| {
            for (o, (v, (m, s))) in out.iter_mut().zip(
                values
                    .iter()
                    .zip(mean.iter().cycle().zip(std.iter().cycle())),
            ) {
                *o = (v - m) / s;
            }
        };
        for (i, &index) in indices.iter().enumerate() {
            let (d, row) = self.rows[index];
            let (data, row) = (&self.datasets[d as usize], row as usize);
            data.read_x(row, &mut buffer).map_err(io)?;
            let out = x.index_axis_mut(ndarray::Axis(0), i);
            standardize(
                out.into_slice().expect("standard layout"),
                &buffer,
                &self.stats.x_mean,
                &self.stats.x_std,
            );
            data.read_y(row, &mut buffer).map_err(io)?;
            let out = y.index_axis_mut(ndarray::Axis(0), i);
            standardize(
                out.into_slice().expect("standard layout"),
                &buffer,
                &self.stats.y_mean,
                &self.stats.y_std,
            );
            for (k, r) in data.ratios(row).iter().enumerate() {
                z[(i, k)] = *r;
            }
            real_frames.push(data.real_frames[row] as usize);
        }
        Ok(Batch {
            x: x.into_dyn(),
            y: y.into_dyn(),
            z: z.into_dyn(),
            real_frames,
        })
    }
}

/// Opens dataset folders to read together: their windows must have one shape.
pub(crate) fn open_datasets(folders: &[PathBuf]) -> anyhow::Result<Vec<Dataset>> {
    let datasets = folders
        .iter()
        .map(|folder| {
            Dataset::open(folder)
                .with_context(|| format!("reading the dataset {}", folder.display()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    if let Some(first) = datasets.first() {
        for data in &datasets[1..] {
            if (data.window, data.channels) != (first.window, first.channels) {
                bail!(
                    "{} has windows of {} x {}, {} of {} x {}",
                    data.folder.display(),
                    data.window,
                    data.channels,
                    first.folder.display(),
                    first.window,
                    first.channels
                );
            }
        }
    }
    Ok(datasets)
}

/// The rows of `datasets`, standardized by `stats` as they are read: training (at most
/// `limit`), and validation in its two groups (each at most a ninth of `limit`), less the rows
/// of clips whose path contains one of `leave_out`.
pub(crate) struct Split<'a> {
    pub(crate) training: StreamedRows<'a>,
    /// Clips of whole actions never trained on (`prepare --hold-out`).
    pub(crate) held_out: StreamedRows<'a>,
    /// The random validation clips of the actions trained on.
    pub(crate) other: StreamedRows<'a>,
}

impl Split<'_> {
    /// Validation windows, both groups.
    pub(crate) fn validation_len(&self) -> usize {
        self.held_out.len() + self.other.len()
    }
}

/// See [`Split`].
pub(crate) fn split<'a>(
    datasets: &'a [Dataset],
    stats: &FeatureStats,
    limit: Option<usize>,
    leave_out: &[String],
) -> Split<'a> {
    // Per dataset, whether each of its clips is left out.
    let left_out: Vec<Vec<bool>> = datasets
        .iter()
        .map(|data| {
            data.clip_names
                .iter()
                .map(|clip| leave_out.iter().any(|text| clip.contains(text.as_str())))
                .collect()
        })
        .collect();
    let rows = |keep: &dyn Fn(&Dataset, usize) -> bool, limit: Option<usize>| {
        let rows: Vec<(u32, u32)> = datasets
            .iter()
            .enumerate()
            .flat_map(|(d, data)| {
                let left_out = &left_out[d];
                (0..data.rows)
                    .filter(move |&r| {
                        let gone = data
                            .row_clip
                            .get(r)
                            .is_some_and(|&clip| left_out[clip as usize]);
                        !gone && keep(data, r)
                    })
                    .map(move |r| (d as u32, r as u32))
            })
            .take(limit.unwrap_or(usize::MAX))
            .collect();
        StreamedRows {
            datasets,
            rows,
            stats: stats.clone(),
        }
    };
    let validation_limit = limit.map(|n| n.div_ceil(9));
    Split {
        training: rows(&|data, r| !data.validation[r], limit),
        held_out: rows(
            &|data, r| data.validation[r] && data.held_out[r],
            validation_limit,
        ),
        other: rows(
            &|data, r| data.validation[r] && !data.held_out[r],
            validation_limit,
        ),
    }
}

/// Every `--leave-out` text must name some clip: a mistyped action would otherwise train on
/// everything and say nothing.
fn check_leave_out(datasets: &[Dataset], leave_out: &[String]) -> anyhow::Result<()> {
    if leave_out.is_empty() {
        return Ok(());
    }
    if let Some(data) = datasets
        .iter()
        .find(|d| d.clip_names.is_empty() || d.clip_names.iter().any(String::is_empty))
    {
        bail!(
            "{}: its manifest does not name each row's clip (prepared before `windows` held \
             them), so --leave-out cannot tell its rows apart",
            data.folder.display()
        );
    }
    for text in leave_out {
        let named = datasets
            .iter()
            .flat_map(|d| &d.clip_names)
            .any(|clip| clip.contains(text.as_str()));
        if !named {
            bail!("--leave-out {text:?}: no clip of the datasets has it in its path");
        }
    }
    Ok(())
}

/// The validation losses of one epoch: of each group (`None` for an empty one), and of both
/// together, each group weighted by its windows.
#[derive(Default)]
struct ValidationLosses {
    pooled: Losses,
    held_out: Option<Losses>,
    other: Option<Losses>,
}

fn validate(
    model: &mocap_nn::Model<f32>,
    split: &Split<'_>,
    batch_size: usize,
    weights: mocap_nn::LossWeights,
) -> std::io::Result<ValidationLosses> {
    let group = |rows: &StreamedRows<'_>| -> std::io::Result<Option<Losses>> {
        if rows.len() == 0 {
            return Ok(None);
        }
        evaluate(model, rows, batch_size, weights).map(Some)
    };
    let (held_out, other) = (group(&split.held_out)?, group(&split.other)?);
    let pooled = Losses::weighted_mean(
        [(held_out, &split.held_out), (other, &split.other)]
            .into_iter()
            .filter_map(|(losses, rows)| Some((losses?, rows.len()))),
    );
    Ok(ValidationLosses {
        pooled,
        held_out,
        other,
    })
}

/// The statistics a model trained on `datasets` keeps: their standardization, pooled.
pub(crate) fn feature_stats(datasets: &[Dataset]) -> anyhow::Result<FeatureStats> {
    let mocap_dataset::Statistics {
        x_mean,
        x_std,
        y_mean,
        y_std,
    } = pooled_statistics(datasets)?;
    Ok(FeatureStats {
        x_mean,
        x_std,
        y_mean,
        y_std,
    })
}

/// Per channel of X (standardized), the noise that Gaussian noise of RMS length `cm` on each
/// joint position gives (SPEC's features: 22 points, the first the reference point, always
/// zero; then root velocity x, z in cm/frame, and yaw velocity in rad/frame).
pub(crate) fn input_noise(stats: &FeatureStats, cm: f64) -> Vec<f32> {
    let channels = stats.x_std.len();
    // Per coordinate, as `eval --jitter` draws it.
    let cm = cm / 3f64.sqrt();
    (0..channels)
        .map(|c| {
            let cm_noise = match c {
                0..3 => 0.0,
                // The difference of two noisy positions.
                _ if c + 3 == channels || c + 2 == channels => cm * std::f64::consts::SQRT_2,
                // The turn of a line between hips some 20 cm apart, differenced.
                _ if c + 1 == channels => cm * std::f64::consts::SQRT_2 / 10.0,
                _ => cm,
            };
            (cm_noise / f64::from(stats.x_std[c])) as f32
        })
        .collect()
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

fn csv_line(
    epoch: usize,
    step: u64,
    train: &Losses,
    validation: &ValidationLosses,
    seconds: f64,
) -> String {
    let group = |l: Option<Losses>| l.map_or(String::new(), |l| format!("{:.6}", l.total));
    format!(
        "{epoch},{step},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{seconds:.1},{},{}\n",
        train.total,
        train.reconstruction,
        train.smoothness,
        validation.pooled.total,
        validation.pooled.reconstruction,
        validation.pooled.smoothness,
        group(validation.held_out),
        group(validation.other),
    )
}

/// The loss curve's columns. A curve written without the last two (by an older
/// version) gets them, empty, when a run resumes.
const CSV_HEADER: &str = "epoch,step,train_loss,train_reconstruction,train_smoothness,validation_loss,validation_reconstruction,validation_smoothness,seconds,validation_held_out_loss,validation_other_loss\n";
const CSV_HEADER_BEFORE_GROUPS: &str = "epoch,step,train_loss,train_reconstruction,train_smoothness,validation_loss,validation_reconstruction,validation_smoothness,seconds\n";

/// A loss curve to resume, in today's columns.
fn curve_in_current_columns(text: String) -> String {
    match text.strip_prefix(CSV_HEADER_BEFORE_GROUPS) {
        Some(lines) => {
            let mut out = CSV_HEADER.to_string();
            for line in lines.lines() {
                out.push_str(line);
                out.push_str(",,\n");
            }
            out
        }
        None => text,
    }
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
    let datasets = open_datasets(&args.datasets)?;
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
        _ => CSV_HEADER.to_string(),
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
        csv.push_str(&csv_line(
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
