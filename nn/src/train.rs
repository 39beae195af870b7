//! Training: shuffled mini-batches, the paper's loss, Adam; evaluation without gradients.

use crate::adam::{Adam, AdamConfig};
use crate::model::{LossWeights, Model, ModelVars, training_loss};
use crate::rng::Rng;
use crate::tape::{Gradients, Tape, Var};
use ndarray::{ArrayD, ArrayView2, ArrayView3, Axis};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// Standardized training windows: `x`, `y` `(windows, frames, channels)`, `z` `(windows, ratios)`.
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
    pub fn batch(&self, indices: &[usize]) -> (ArrayD<f32>, ArrayD<f32>, ArrayD<f32>) {
        (
            self.x.select(Axis(0), indices).into_dyn(),
            self.y.select(Axis(0), indices).into_dyn(),
            self.z.select(Axis(0), indices).into_dyn(),
        )
    }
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
    /// stop it early. Returns the mean loss of the batches taken and whether the epoch ended.
    pub fn train_epoch(
        &mut self,
        data: &Windows<'_>,
        mut on_step: impl FnMut(&StepReport) -> ControlFlow<()>,
    ) -> (Losses, bool) {
        let order = self.epoch_order(self.state.epoch, data.len());
        let batches: Vec<&[usize]> = order.chunks(self.state.batch_size).collect();
        let mut sum = Losses::default();
        let mut windows = 0usize;
        while self.state.batch_in_epoch < batches.len() {
            let indices = batches[self.state.batch_in_epoch];
            let (x, y, z) = data.batch(indices);
            let losses = self.step(x, y, z);
            self.state.batch_in_epoch += 1;
            add_weighted(&mut sum, &losses, indices.len());
            windows += indices.len();
            let report = StepReport {
                losses,
                batch: self.state.batch_in_epoch,
                batches: batches.len(),
                windows: indices.len(),
            };
            if on_step(&report).is_break() && self.state.batch_in_epoch < batches.len() {
                return (mean(sum, windows), false);
            }
        }
        self.state.epoch += 1;
        self.state.batch_in_epoch = 0;
        (mean(sum, windows), true)
    }
}

/// The mean loss of `model` over `data` (forward passes only), in batches of `batch_size`.
pub fn evaluate(
    model: &Model<f32>,
    data: &Windows<'_>,
    batch_size: usize,
    weights: LossWeights,
) -> Losses {
    let mut sum = Losses::default();
    let indices: Vec<usize> = (0..data.len()).collect();
    for chunk in indices.chunks(batch_size.max(1)) {
        let mut tape = Tape::new();
        let vars = model.record(&mut tape, false);
        let (_, losses) = batch_loss(model, &mut tape, &vars, data.batch(chunk), weights);
        add_weighted(&mut sum, &losses, chunk.len());
    }
    mean(sum, data.len())
}

/// Records the network and the training loss of one batch `(x, y, z)` on `tape`: the loss to
/// differentiate, and the values of its terms.
fn batch_loss<'p>(
    model: &Model<f32>,
    tape: &mut Tape<'p, f32>,
    vars: &ModelVars,
    (x, y, z): (ArrayD<f32>, ArrayD<f32>, ArrayD<f32>),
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
