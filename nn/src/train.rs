//! Training: shuffled mini-batches, the paper's loss, Adam; evaluation without gradients.

use crate::adam::{Adam, AdamConfig};
use crate::model::{LossWeights, Model, ModelVars, training_loss_over_frames};
use crate::rng::Rng;
use crate::tape::{Gradients, Tape, Var};
use ndarray::{ArrayD, ArrayView2, ArrayView3, Axis};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// One batch as the network takes it, standardized.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Inputs (source features), `(windows, frames, channels)`.
    pub x: ArrayD<f32>,
    /// Targets (retargeted features), as `x`.
    pub y: ArrayD<f32>,
    /// Bone ratios of the target bodies, `(windows, ratios)`.
    pub z: ArrayD<f32>,
    /// Per window, the frames of real motion at its start: the loss counts only those (a
    /// clip shorter than a window is padded to one with its last pose).
    pub real_frames: Vec<usize>,
}

impl Batch {
    /// A batch of windows that are motion to their end.
    pub fn whole(x: ArrayD<f32>, y: ArrayD<f32>, z: ArrayD<f32>) -> Batch {
        let (windows, frames) = (x.shape()[0], x.shape()[1]);
        Batch {
            x,
            y,
            z,
            real_frames: vec![frames; windows],
        }
    }
}

/// Denoising (Holden et al. 2015 trained their motion manifold so): each training step
/// corrupts its inputs X, the targets Y staying clean, so that the network learns to map
/// noisy capture onto clean motion. Drawn from the run's seed and the step, so a resumed run
/// corrupts as the uninterrupted one would.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Corruption {
    /// Per channel of X, the largest deviation of the Gaussian noise added (standardized
    /// units): each window draws its own share of it, uniform in 0 to 1, so that clean and
    /// noisy inputs are both seen.
    pub noise: Vec<f32>,
    /// The chance that a frame of X repeats the one before it: a frame dropped and its
    /// neighbour held, as capture hiccups.
    pub hold: f64,
}

impl Corruption {
    /// Corrupts `x (windows, frames, channels)` in place, drawing from `rng`.
    ///
    /// # Panics
    /// When `x`'s channels are not `noise`'s.
    pub fn apply(&self, x: &mut ArrayD<f32>, rng: &mut Rng) {
        let shape = x.shape().to_vec();
        assert_eq!(
            shape[2],
            self.noise.len(),
            "one noise deviation per channel"
        );
        let mut x = x
            .view_mut()
            .into_dimensionality::<ndarray::Ix3>()
            .expect("x is (windows, frames, channels)");
        for mut window in x.outer_iter_mut() {
            let share = rng.uniform() as f32;
            for t in 1..shape[1] {
                if self.hold > 0.0 && rng.uniform() < self.hold {
                    let before = window.index_axis(Axis(0), t - 1).to_owned();
                    window.index_axis_mut(Axis(0), t).assign(&before);
                }
            }
            for mut frame in window.outer_iter_mut() {
                for (value, &deviation) in frame.iter_mut().zip(&self.noise) {
                    if deviation > 0.0 {
                        *value += share * deviation * rng.normal() as f32;
                    }
                }
            }
        }
    }
}

/// Where training windows come from: memory ([`Windows`]) or files read as batches are needed
/// (a dataset larger than memory). The trainer asks for the next batch on a second thread
/// while the current one trains, so a source must be shareable between threads.
pub trait WindowSource: Sync {
    /// Number of windows.
    fn len(&self) -> usize;

    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The windows at `indices` as one batch; an error (a file that cannot be read) ends the
    /// epoch with it.
    fn batch(&self, indices: &[usize]) -> std::io::Result<Batch>;
}

/// Standardized training windows in memory: `x`, `y` `(windows, frames, channels)`, `z`
/// `(windows, ratios)`.
#[derive(Debug, Clone, Copy)]
pub struct Windows<'a> {
    /// Network inputs (source features).
    pub x: ArrayView3<'a, f32>,
    /// Targets (retargeted features).
    pub y: ArrayView3<'a, f32>,
    /// Bone ratios of the target bodies.
    pub z: ArrayView2<'a, f32>,
}

impl Windows<'_> {
    /// Number of windows.
    pub fn len(&self) -> usize {
        self.x.dim().0
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The windows at `indices` as one batch.
    pub fn batch(&self, indices: &[usize]) -> Batch {
        Batch::whole(
            self.x.select(Axis(0), indices).into_dyn(),
            self.y.select(Axis(0), indices).into_dyn(),
            self.z.select(Axis(0), indices).into_dyn(),
        )
    }
}

impl WindowSource for Windows<'_> {
    fn len(&self) -> usize {
        Windows::len(self)
    }

    fn batch(&self, indices: &[usize]) -> std::io::Result<Batch> {
        Ok(Windows::batch(self, indices))
    }
}

/// Calls `each` on the batches of `data` at `batches`, in order, each read (and passed to
/// `prepare` with its position in `batches`) on a second thread while the one before is in
/// `each` (one batch ahead: memory for two). Stops at the first error, or when `each` breaks.
fn prefetched<S: WindowSource + ?Sized>(
    data: &S,
    batches: &[&[usize]],
    prepare: impl Fn(usize, &mut Batch) + Send,
    mut each: impl FnMut(&[usize], Batch) -> ControlFlow<()>,
) -> std::io::Result<()> {
    std::thread::scope(|scope| {
        let (sender, receiver) = std::sync::mpsc::sync_channel(1);
        scope.spawn(move || {
            for (position, indices) in batches.iter().enumerate() {
                let batch = data.batch(indices).map(|mut batch| {
                    prepare(position, &mut batch);
                    batch
                });
                let failed = batch.is_err();
                // A closed channel: the consumer stopped early.
                if sender.send(batch).is_err() || failed {
                    break;
                }
            }
        });
        for indices in batches {
            let batch = receiver
                .recv()
                .map_err(|_| std::io::Error::other("the batch reader stopped"))??;
            if each(indices, batch).is_break() {
                break;
            }
        }
        // Dropping the receiver here ends a reader still waiting to send.
        Ok(())
    })
}

/// Where a training run is: enough, with the weights and Adam's moments, to resume it exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingState {
    /// Seed of the shuffles (each epoch's order derives from it and the epoch number).
    pub seed: u64,
    /// Epochs completed.
    pub epoch: usize,
    /// Batches of the current epoch already taken.
    pub batch_in_epoch: usize,
    /// Adam steps over the whole run.
    pub global_step: u64,
    /// Windows per batch.
    pub batch_size: usize,
    /// The loss's term weights.
    pub loss_weights: LossWeights,
    /// How training inputs are corrupted (denoising); none by default.
    #[serde(default)]
    pub corruption: Option<Corruption>,
    /// How the learning rate falls over the run; Adam's rate stays as set without one.
    #[serde(default)]
    pub schedule: Option<CosineSchedule>,
}

/// The learning rate from `start` at the first step down to `end` at the last of `steps`
/// (and after), along half a cosine (Loshchilov and Hutter's annealing, without restarts).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CosineSchedule {
    /// The rate of the first step.
    pub start: f64,
    /// The rate of the last step.
    pub end: f64,
    /// Steps of the run.
    pub steps: u64,
}

impl CosineSchedule {
    /// The rate of step `step` (counted from 0).
    pub fn rate(&self, step: u64) -> f64 {
        let last = self.steps.saturating_sub(1).max(1);
        let progress = (step as f64 / last as f64).min(1.0);
        self.end + (self.start - self.end) * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos())
    }
}

/// The loss of one batch or a mean over many.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Losses {
    /// Weighted sum, what is minimized.
    pub total: f64,
    /// Mean squared error.
    pub reconstruction: f64,
    /// Temporal smoothness term.
    pub smoothness: f64,
}

impl Losses {
    /// The mean of several means, each weighted by its count of windows (pooling the
    /// validation groups of an epoch, as one pass over them all would average them).
    pub fn weighted_mean(parts: impl IntoIterator<Item = (Losses, usize)>) -> Losses {
        let (mut sum, mut count) = (Losses::default(), 0);
        for (losses, windows) in parts {
            add_weighted(&mut sum, &losses, windows);
            count += windows;
        }
        mean(sum, count)
    }
}

/// Reported after every step.
#[derive(Debug, Clone, Copy)]
pub struct StepReport {
    /// The step's batch losses.
    pub losses: Losses,
    /// Batches done in this epoch and in it altogether.
    pub batch: usize,
    /// Batches of the epoch.
    pub batches: usize,
    /// Windows in this step's batch.
    pub windows: usize,
}

/// A model with its optimizer and the run's position.
#[derive(Debug, Clone)]
pub struct Trainer {
    /// The network being trained.
    pub model: Model<f32>,
    /// Adam and its moments.
    pub adam: Adam<f32>,
    /// Epoch, batch and step counts, seed.
    pub state: TrainingState,
    /// The last step's gradient buffers, reused by the next (see [`Tape::backward_reusing`]).
    spare: Option<Gradients<f32>>,
}

impl Trainer {
    /// A run starting from `model` with fresh Adam moments.
    pub fn new(
        model: Model<f32>,
        adam: AdamConfig,
        seed: u64,
        batch_size: usize,
        loss_weights: LossWeights,
    ) -> Trainer {
        assert!(batch_size > 0, "batch size must be positive");
        let adam = Adam::new(&model.params, adam);
        Trainer {
            model,
            adam,
            state: TrainingState {
                seed,
                epoch: 0,
                batch_in_epoch: 0,
                global_step: 0,
                batch_size,
                loss_weights,
                corruption: None,
                schedule: None,
            },
            spare: None,
        }
    }

    /// A run continuing from saved parts (a checkpoint).
    pub fn resume(model: Model<f32>, adam: Adam<f32>, state: TrainingState) -> Trainer {
        Trainer {
            model,
            adam,
            state,
            spare: None,
        }
    }

    /// One Adam step on one batch of whole windows; returns the batch's loss before the step.
    pub fn step(&mut self, x: ArrayD<f32>, y: ArrayD<f32>, z: ArrayD<f32>) -> Losses {
        self.step_batch(Batch::whole(x, y, z))
    }

    /// One Adam step on `batch` (its inputs corrupted first, if the run says so); returns the
    /// batch's loss before the step.
    pub fn step_batch(&mut self, mut batch: Batch) -> Losses {
        corrupt(
            self.state.corruption.as_ref(),
            self.state.seed,
            self.state.global_step,
            &mut batch,
        );
        self.step_corrupted(batch)
    }

    /// [`Trainer::step_batch`] on a batch already corrupted for this step.
    fn step_corrupted(&mut self, batch: Batch) -> Losses {
        if let Some(schedule) = &self.state.schedule {
            self.adam.config.learning_rate = schedule.rate(self.state.global_step);
        }
        let spare = self.spare.take().unwrap_or_else(Gradients::empty);
        let (losses, grads, vars) = {
            let mut tape = Tape::new();
            let vars = self.model.record(&mut tape, true);
            let (total, losses) = batch_loss(
                &self.model,
                &mut tape,
                &vars,
                batch,
                self.state.loss_weights,
            );
            let mut gradients = tape.backward_reusing(total, spare);
            let grads: Vec<ArrayD<f32>> = vars
                .params
                .iter()
                .zip(self.model.params.tensors())
                .map(|(&v, t)| {
                    gradients
                        .take(v)
                        .unwrap_or_else(|| ArrayD::zeros(t.raw_dim()))
                })
                .collect();
            (losses, grads, vars.params)
        };
        self.adam.update(&mut self.model.params, &grads);
        let mut spare = Gradients::empty();
        for (var, grad) in vars.into_iter().zip(grads) {
            spare.put(var, grad);
        }
        self.spare = Some(spare);
        self.state.global_step += 1;
        losses
    }

    /// The order of windows in epoch `epoch`: a permutation drawn from the seed and the epoch.
    pub fn epoch_order(&self, epoch: usize, windows: usize) -> Vec<usize> {
        let mut order: Vec<usize> = (0..windows).collect();
        let stream = self.state.seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        Rng::new(stream).shuffle(&mut order);
        order
    }

    /// Trains on the rest of the current epoch (from `state.batch_in_epoch`); `on_step` may
    /// stop it early. Returns the mean loss of the batches taken and whether the epoch ended;
    /// an error reading a batch ends it there (the steps before it are kept).
    pub fn train_epoch<S: WindowSource + ?Sized>(
        &mut self,
        data: &S,
        mut on_step: impl FnMut(&StepReport) -> ControlFlow<()>,
    ) -> std::io::Result<(Losses, bool)> {
        let order = self.epoch_order(self.state.epoch, data.len());
        let batches: Vec<&[usize]> = order.chunks(self.state.batch_size).collect();
        let mut sum = Losses::default();
        let mut windows = 0usize;
        let total = batches.len();
        let start = self.state.batch_in_epoch.min(total);
        // Denoising draws on the reader's thread, beside the step before: its normals cost
        // as much as a fifth of a small model's step.
        let (corruption, seed, first_step) = (
            self.state.corruption.clone(),
            self.state.seed,
            self.state.global_step,
        );
        let prepare = |position: usize, batch: &mut Batch| {
            corrupt(
                corruption.as_ref(),
                seed,
                first_step + position as u64,
                batch,
            );
        };
        prefetched(data, &batches[start..], prepare, |indices, batch| {
            let losses = self.step_corrupted(batch);
            self.state.batch_in_epoch += 1;
            add_weighted(&mut sum, &losses, indices.len());
            windows += indices.len();
            let report = StepReport {
                losses,
                batch: self.state.batch_in_epoch,
                batches: total,
                windows: indices.len(),
            };
            on_step(&report)
        })?;
        if self.state.batch_in_epoch < total {
            return Ok((mean(sum, windows), false));
        }
        self.state.epoch += 1;
        self.state.batch_in_epoch = 0;
        Ok((mean(sum, windows), true))
    }
}

/// The mean loss of `model` over `data` (forward passes only), in batches of `batch_size`.
pub fn evaluate<S: WindowSource + ?Sized>(
    model: &Model<f32>,
    data: &S,
    batch_size: usize,
    weights: LossWeights,
) -> std::io::Result<Losses> {
    let mut sum = Losses::default();
    let indices: Vec<usize> = (0..data.len()).collect();
    let batches: Vec<&[usize]> = indices.chunks(batch_size.max(1)).collect();
    prefetched(
        data,
        &batches,
        |_, _| {},
        |chunk, batch| {
            let mut tape = Tape::new();
            let vars = model.record(&mut tape, false);
            let (_, losses) = batch_loss(model, &mut tape, &vars, batch, weights);
            add_weighted(&mut sum, &losses, chunk.len());
            ControlFlow::Continue(())
        },
    )?;
    Ok(mean(sum, data.len()))
}

/// Corrupts `batch`'s inputs as `corruption` says (if any) for step `step` of the run seeded
/// `seed`: the same draws whichever thread makes them and however the run was interrupted.
fn corrupt(corruption: Option<&Corruption>, seed: u64, step: u64, batch: &mut Batch) {
    if let Some(corruption) = corruption {
        let stream = seed.rotate_left(17) ^ step.wrapping_mul(0xD1B5_4A32_D192_ED03);
        corruption.apply(&mut batch.x, &mut Rng::new(stream));
    }
}

/// Records the network and the training loss of one batch on `tape`: the loss to
/// differentiate, and the values of its terms.
fn batch_loss<'p>(
    model: &Model<f32>,
    tape: &mut Tape<'p, f32>,
    vars: &ModelVars,
    batch: Batch,
    weights: LossWeights,
) -> (Var, Losses) {
    let (x, y, z) = (
        tape.input(batch.x, false),
        tape.input(batch.y, false),
        tape.input(batch.z, false),
    );
    let (_, output) = model.forward(tape, vars, x, z);
    let (total, reconstruction, smoothness) =
        training_loss_over_frames(tape, output, y, &batch.real_frames, weights);
    let losses = Losses {
        total: scalar(tape, total),
        reconstruction: scalar(tape, reconstruction),
        smoothness: scalar(tape, smoothness),
    };
    (total, losses)
}

fn scalar(tape: &Tape<'_, f32>, var: Var) -> f64 {
    f64::from(tape.value(var).first().copied().expect("a scalar"))
}

fn add_weighted(sum: &mut Losses, losses: &Losses, weight: usize) {
    let w = weight as f64;
    sum.total += w * losses.total;
    sum.reconstruction += w * losses.reconstruction;
    sum.smoothness += w * losses.smoothness;
}

fn mean(sum: Losses, count: usize) -> Losses {
    let n = count.max(1) as f64;
    Losses {
        total: sum.total / n,
        reconstruction: sum.reconstruction / n,
        smoothness: sum.smoothness / n,
    }
}
