//! Training's data side: prepared datasets read as the network's batches (standardized as
//! they are read, a batch in memory at a time), the split into training and the two
//! validation groups, the statistics a model keeps, denoising noise per channel, the loss
//! curve; and the windows the denoiser learns from.

use std::path::PathBuf;

use mocap_dataset::filter::{EVAL_CUTOFF_HZ, low_pass_signal};
use mocap_dataset::{Dataset, pooled_statistics};
use mocap_nn::{
    AdamConfig, Batch, Corruption, CosineSchedule, Denoiser, DenoiserTraining, FeatureStats,
    LossWeights, Losses, Model, ModelConfig, Rng, Trainer, WindowSource, evaluate,
    mean_joint_distance,
};
use ndarray::{Array2, Array3, ArrayD, Axis, Slice};
use serde::Serialize;

use crate::error::PipelineError;
use crate::model::JOINT_CHANNELS;

/// Opens dataset folders to read together: their windows must have one shape.
pub fn open_datasets(folders: &[PathBuf]) -> Result<Vec<Dataset>, PipelineError> {
    let datasets = folders
        .iter()
        .map(|folder| Dataset::open(folder).map_err(PipelineError::Dataset))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(first) = datasets.first() {
        for data in &datasets[1..] {
            if (data.window, data.channels) != (first.window, first.channels) {
                return Err(PipelineError::Training(format!(
                    "{} has windows of {} x {}, {} of {} x {}",
                    data.folder.display(),
                    data.window,
                    data.channels,
                    first.folder.display(),
                    first.window,
                    first.channels
                )));
            }
        }
    }
    Ok(datasets)
}

/// The rows of one split of one or more datasets, read from disk a batch at a time and
/// standardized by the statistics the model keeps: memory holds a batch, not the dataset.
#[derive(Debug)]
pub struct StreamedRows<'a> {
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

/// The rows of `datasets`, standardized by `stats` as they are read: training (at most
/// `limit`), and validation in its two groups (each at most a ninth of `limit`), less the rows
/// of clips whose path contains one of `leave_out`.
#[derive(Debug)]
pub struct Split<'a> {
    /// The training rows.
    pub training: StreamedRows<'a>,
    /// Clips of whole actions never trained on (`prepare --hold-out`).
    pub held_out: StreamedRows<'a>,
    /// The random validation clips of the actions trained on.
    pub other: StreamedRows<'a>,
}

impl Split<'_> {
    /// Validation windows, both groups.
    pub fn validation_len(&self) -> usize {
        self.held_out.len() + self.other.len()
    }
}

/// See [`Split`].
pub fn split<'a>(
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
pub fn check_leave_out(datasets: &[Dataset], leave_out: &[String]) -> Result<(), PipelineError> {
    if leave_out.is_empty() {
        return Ok(());
    }
    if let Some(data) = datasets
        .iter()
        .find(|d| d.clip_names.is_empty() || d.clip_names.iter().any(String::is_empty))
    {
        return Err(PipelineError::Training(format!(
            "{}: its manifest does not name each row's clip (prepared before `windows` held \
             them), so --leave-out cannot tell its rows apart",
            data.folder.display()
        )));
    }
    for text in leave_out {
        let named = datasets
            .iter()
            .flat_map(|d| &d.clip_names)
            .any(|clip| clip.contains(text.as_str()));
        if !named {
            return Err(PipelineError::Training(format!(
                "--leave-out {text:?}: no clip of the datasets has it in its path"
            )));
        }
    }
    Ok(())
}

/// The validation losses of one epoch: of each group (`None` for an empty one), and of both
/// together, each group weighted by its windows.
#[derive(Debug, Clone, Copy, Default)]
pub struct ValidationLosses {
    /// Both groups together.
    pub pooled: Losses,
    /// The actions held out whole.
    pub held_out: Option<Losses>,
    /// The validation clips of the actions trained on.
    pub other: Option<Losses>,
}

/// The validation losses of `model` on `split`'s two validation groups.
pub fn validate(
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
pub fn feature_stats(datasets: &[Dataset]) -> Result<FeatureStats, PipelineError> {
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
pub fn input_noise(stats: &FeatureStats, cm: f64) -> Vec<f32> {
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
pub fn model_config(data: &Dataset, widths: [usize; 3], kernel: usize) -> ModelConfig {
    ModelConfig {
        frames: data.window,
        channels: data.channels,
        ratios: 5,
        widths,
        kernel,
    }
}

/// One epoch's line of the loss curve ([`LOSS_CSV_HEADER`]).
pub fn loss_csv_line(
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

/// The loss curve's columns (`train --loss-csv`). A curve written without the last two (by an older
/// version) gets them, empty, when a run resumes.
pub const LOSS_CSV_HEADER: &str = "epoch,step,train_loss,train_reconstruction,train_smoothness,validation_loss,validation_reconstruction,validation_smoothness,seconds,validation_held_out_loss,validation_other_loss\n";
const CSV_HEADER_BEFORE_GROUPS: &str = "epoch,step,train_loss,train_reconstruction,train_smoothness,validation_loss,validation_reconstruction,validation_smoothness,seconds\n";

/// A loss curve to resume, in today's columns.
pub fn curve_in_current_columns(text: String) -> String {
    match text.strip_prefix(CSV_HEADER_BEFORE_GROUPS) {
        Some(lines) => {
            let mut out = LOSS_CSV_HEADER.to_string();
            for line in lines.lines() {
                out.push_str(line);
                out.push_str(",,\n");
            }
            out
        }
        None => text,
    }
}

/// Windows of the 63 joint channels held in memory, `(windows, frames, 63)`, with their real
/// frames: what the denoiser learns from.
#[derive(Debug, Clone)]
pub struct JointWindows {
    /// The windows' joint channels of X, unstandardized (cm).
    pub values: Array3<f32>,
    /// Each window's frames of real motion (the rest holds its last pose).
    pub real: Vec<usize>,
}

impl JointWindows {
    /// The windows at `indices`, and their real frames.
    pub fn batch(&self, indices: &[usize]) -> (ArrayD<f32>, Vec<usize>) {
        let values = self.values.select(Axis(0), indices).into_dyn();
        (values, indices.iter().map(|&i| self.real[i]).collect())
    }
}

/// Each window of X once (a row per body shares it), split as the rows are: the training
/// side (at most `limit`) and the validation side.
pub fn joint_windows(
    datasets: &[Dataset],
    limit: Option<usize>,
) -> Result<(JointWindows, JointWindows), PipelineError> {
    let mut picked: [Vec<(usize, usize)>; 2] = [Vec::new(), Vec::new()];
    for (d, data) in datasets.iter().enumerate() {
        let windows = data
            .x_index
            .iter()
            .map(|&i| i as usize + 1)
            .max()
            .unwrap_or(0);
        let mut seen = vec![false; windows];
        for row in 0..data.rows {
            let window = data.x_index[row] as usize;
            if !std::mem::replace(&mut seen[window], true) {
                picked[usize::from(data.validation[row])].push((d, row));
            }
        }
    }
    if let Some(limit) = limit {
        picked[0].truncate(limit);
    }
    let Some(first) = datasets.first() else {
        return Err(PipelineError::Training("no dataset".into()));
    };
    let (frames, channels) = (first.window, first.channels);
    if channels < JOINT_CHANNELS.end {
        return Err(PipelineError::Training(format!(
            "{} has {channels} values a frame; the denoiser needs SPEC.md's 69",
            first.folder.display()
        )));
    }
    let mut buffer = vec![0f32; frames * channels];
    let mut read = |rows: &[(usize, usize)]| -> Result<JointWindows, PipelineError> {
        let mut values = Array3::<f32>::zeros((rows.len(), frames, JOINT_CHANNELS.len()));
        let mut real = Vec::with_capacity(rows.len());
        for (i, &(d, row)) in rows.iter().enumerate() {
            datasets[d].read_x(row, &mut buffer)?;
            let window = ndarray::ArrayView2::from_shape((frames, channels), &buffer[..])
                .expect("a window's values");
            values
                .index_axis_mut(Axis(0), i)
                .assign(&window.slice_axis(Axis(1), Slice::from(JOINT_CHANNELS)));
            real.push(datasets[d].real_frames[row] as usize);
        }
        Ok(JointWindows { values, real })
    };
    Ok((read(&picked[0])?, read(&picked[1])?))
}

/// Distances to the clean windows (cm, mean over joints and real frames) under Gaussian
/// noise of RMS length `cm` on every joint (seeded): the noisy windows, the same low-passed
/// at `eval`'s filter cutoff, and the denoiser's answer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DenoiserValidation {
    /// The noisy windows' distance.
    pub noisy_cm: f64,
    /// The low-passed windows'.
    pub low_pass_cm: f64,
    /// The denoiser's answer's.
    pub denoised_cm: f64,
}

/// [`DenoiserValidation`] of `model` on `windows`; `None` where there is none.
pub fn validate_denoiser(
    model: &Denoiser<f32>,
    windows: &JointWindows,
    cm: f64,
    seed: u64,
) -> Option<DenoiserValidation> {
    if windows.real.is_empty() {
        return None;
    }
    let mut rng = Rng::new(seed);
    let sigma = cm / 3f64.sqrt();
    let mut sums = [0.0; 3];
    let mut frames = 0;
    for (clean, &real) in windows.values.axis_iter(Axis(0)).zip(&windows.real) {
        let clean = clean.slice_axis(Axis(0), Slice::from(..real));
        let noisy = clean.mapv(|v| v + (sigma * rng.normal()) as f32);
        let mut filtered = noisy.clone();
        for mut channel in filtered.columns_mut() {
            let signal: Vec<f64> = channel.iter().map(|&v| f64::from(v)).collect();
            let low = low_pass_signal(&signal, EVAL_CUTOFF_HZ, 60.0);
            channel.iter_mut().zip(low).for_each(|(v, l)| *v = l as f32);
        }
        let denoised = model.denoise(noisy.view());
        for (sum, answer) in sums.iter_mut().zip([&noisy, &filtered, &denoised]) {
            *sum += mean_joint_distance(answer.view(), clean) * real as f64;
        }
        frames += real;
    }
    let [noisy_cm, low_pass_cm, denoised_cm] = sums.map(|s| s / frames.max(1) as f64);
    Some(DenoiserValidation {
        noisy_cm,
        low_pass_cm,
        denoised_cm,
    })
}

/// A small network (widths 16, 32, 64, kernel 7) trained `epochs` epochs on the training rows
/// of `datasets` by Adam at 1e-3, its inputs denoised by Gaussian noise of RMS length up to
/// `noise_cm` on every joint (`train --noise-cm`): a toy for demos and tests, enough to run the
/// deep methods end to end in seconds. `on_epoch` hears each epoch's training loss.
pub fn train_small_model(
    datasets: &[Dataset],
    epochs: usize,
    noise_cm: f64,
    on_epoch: &mut dyn FnMut(&Losses),
) -> Result<SmallModel, PipelineError> {
    let Some(first) = datasets.first() else {
        return Err(PipelineError::Training("no dataset".into()));
    };
    let stats = feature_stats(datasets)?;
    let config = model_config(first, [16, 32, 64], 7);
    let training = split(datasets, &stats, None, &[]).training;
    let adam = AdamConfig {
        learning_rate: 1e-3,
        ..AdamConfig::default()
    };
    let mut trainer = Trainer::new(Model::new(config, 0), adam, 0, 8, LossWeights::default());
    trainer.state.corruption = Some(Corruption {
        noise: input_noise(&stats, noise_cm),
        hold: 0.0,
    });
    for _ in 0..epochs {
        let (loss, _) = trainer
            .train_epoch(&training, |_| std::ops::ControlFlow::Continue(()))
            .map_err(|e| PipelineError::Training(format!("reading a batch: {e}")))?;
        on_epoch(&loss);
    }
    let read = |e: std::io::Error| PipelineError::Training(format!("reading a batch: {e}"));
    let loss = evaluate(&trainer.model, &training, 16, LossWeights::default()).map_err(read)?;
    Ok(SmallModel {
        windows: training.len(),
        trainer,
        stats,
        loss,
    })
}

/// What [`train_small_model`] trained.
#[derive(Debug)]
pub struct SmallModel {
    /// The network with its Adam state, as a checkpoint saves it.
    pub trainer: Trainer,
    /// The statistics of its data.
    pub stats: FeatureStats,
    /// Its loss on its training windows, uncorrupted, after the last epoch.
    pub loss: Losses,
    /// How many training windows it saw each epoch.
    pub windows: usize,
}

/// About how many frames the denoiser's least squares sample: each costs the taps squared
/// (1,071² for the default kernel: 2.3 M multiply-adds), and neighbouring frames say nearly the
/// same. The prepared Bandai set's 6,404 training windows then give every 6th frame (a minute
/// on a 2-core machine); a small set gives every frame.
const LINEAR_FIT_SAMPLES: usize = 240_000;

/// Solves `model`'s linear branch (its bank, or its one filter) by least squares on the
/// training `windows`, under white noise of levels drawn evenly from 0 to `noise_max_cm` per
/// joint (a third of its square on each axis).
pub fn fit_denoiser_filters(
    model: &mut Denoiser<f32>,
    windows: &JointWindows,
    noise_max_cm: f64,
) -> Result<(), PipelineError> {
    let views: Vec<_> = windows
        .values
        .axis_iter(Axis(0))
        .zip(windows.real.iter().copied())
        .collect();
    let variance = noise_max_cm * noise_max_cm / 9.0;
    let frames: usize = windows.real.iter().sum();
    let step = frames.div_ceil(LINEAR_FIT_SAMPLES).max(1);
    model
        .fit_linear_branch(&views, variance, step)
        .map_err(|why| PipelineError::Training(format!("fitting the linear branch: {why}")))
}

/// One epoch of the denoiser's gradient training over `windows`, shuffled by `seed` and the
/// epoch, `batch` windows a step, the learning rate following `schedule`; `on_batch` hears
/// each step. Returns the epoch's mean training loss (cm²).
pub fn denoiser_epoch(
    run: &mut DenoiserTraining,
    windows: &JointWindows,
    batch: usize,
    schedule: &CosineSchedule,
    seed: u64,
    epoch: usize,
    on_batch: &mut dyn FnMut(),
) -> f64 {
    let mut order: Vec<usize> = (0..windows.real.len()).collect();
    Rng::new(seed ^ (epoch as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)).shuffle(&mut order);
    let mut loss_sum = 0.0;
    for chunk in order.chunks(batch.max(1)) {
        run.adam.config.learning_rate = schedule.rate(run.adam.step);
        let (values, real) = windows.batch(chunk);
        loss_sum += run.step(values, &real) * chunk.len() as f64;
        on_batch();
    }
    loss_sum / windows.real.len().max(1) as f64
}
