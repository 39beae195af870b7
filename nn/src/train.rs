//! Training: shuffled mini-batches, the paper's loss, Adam; evaluation without gradients.

use crate::adam::{Adam, AdamConfig};
use crate::model::{LossWeights, Model, ModelVars, training_loss};
use crate::rng::Rng;
use crate::tape::{Gradients, Tape, Var};
use ndarray::{ArrayD, ArrayView2, ArrayView3, Axis};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// One batch as the network takes it: `x`, `y` `(windows, frames, channels)`, `z` `(windows,
/// ratios)`, standardized.
pub type Batch = (ArrayD<f32>, ArrayD<f32>, ArrayD<f32>);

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

    /// The windows at `indices` as one batch (x, y, z).
    pub fn batch(&self, indices: &[usize]) -> Batch {
        (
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

/// Calls `each` on the batches of `data` at `batches`, in order, each read on a second thread
/// while the one before is in `each` (one batch ahead: memory for two). Stops at the first
/// error, or when `each` breaks.
fn prefetched<S: WindowSource + ?Sized>(
    data: &S,
    batches: &[&[usize]],
    mut each: impl FnMut(&[usize], Batch) -> ControlFlow<()>,
) -> std::io::Result<()> {
    std::thread::scope(|scope| {
        let (sender, receiver) = std::sync::mpsc::sync_channel(1);
        scope.spawn(move || {
            for indices in batches {
                let batch = data.batch(indices);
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

    /// One Adam step on one batch; returns the batch's loss before the step.
    pub fn step(&mut self, x: ArrayD<f32>, y: ArrayD<f32>, z: ArrayD<f32>) -> Losses {
        let spare = self.spare.take().unwrap_or_else(Gradients::empty);
        let (losses, grads, vars) = {
            let mut tape = Tape::new();
            let vars = self.model.record(&mut tape, true);
            let (total, losses) = batch_loss(
                &self.model,
                &mut tape,
                &vars,
                (x, y, z),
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
        prefetched(data, &batches[start..], |indices, (x, y, z)| {
            let losses = self.step(x, y, z);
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
    prefetched(data, &batches, |chunk, batch| {
        let mut tape = Tape::new();
        let vars = model.record(&mut tape, false);
        let (_, losses) = batch_loss(model, &mut tape, &vars, batch, weights);
        add_weighted(&mut sum, &losses, chunk.len());
        ControlFlow::Continue(())
    })?;
    Ok(mean(sum, data.len()))
}

/// Records the network and the training loss of one batch `(x, y, z)` on `tape`: the loss to
/// differentiate, and the values of its terms.
fn batch_loss<'p>(
    model: &Model<f32>,
    tape: &mut Tape<'p, f32>,
    vars: &ModelVars,
    (x, y, z): Batch,
    weights: LossWeights,
) -> (Var, Losses) {
    let (x, y, z) = (
        tape.input(x, false),
        tape.input(y, false),
        tape.input(z, false),
    );
    let (_, output) = model.forward(tape, vars, x, z);
    let (total, reconstruction, smoothness) = training_loss(tape, output, y, weights);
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
