//! The retargeting network of Jang et al. 2018, from scratch on ndarray.
//!
//! - [`Tape`]: reverse-mode automatic differentiation over a closed set of ops (matmul, dense,
//!   bias, conv1d, max-pool, nearest upsampling, ReLU, ELU, reshape, a crop of frames,
//!   concat, sums and means, mean squared error, the temporal smoothness term). Ops run eagerly; one reverse pass
//!   gives every gradient. Generic over [`Scalar`]: `f32` to train, `f64` to check gradients.
//! - [`Model`]: the paper's Table 1 at any widths ([`ModelConfig::paper`] is 60 M parameters),
//!   split into [`Model::encode`] and [`Model::decode`] so that the latent code can be
//!   optimized with the weights frozen.
//! - [`Denoiser`] (not in the paper): a learned denoiser of capture, a bank of multi-channel
//!   filters solved by least squares per noise level, blended stretch by stretch by Stein's
//!   unbiased risk estimate ([`BankBlend`], with the noise's covariances across channels and
//!   over time, [`noise_lag_covariances`]), with an optional deep branch trained by
//!   [`DenoiserTraining`].
//! - [`Adam`], [`Trainer`] (shuffled batches, the paper's loss, exact resume) and
//!   [`Checkpoint`] (`.safetensors` a PyTorch user opens; written atomically).
//!
//! Tensors are `(batch, frames, channels)`, as the paper writes a window (240 x 69); weights
//! are stored in PyTorch's layouts (`Conv1d`: `(out, in, kernel)`, `Linear`: `(out, in)`).
//! Products run through matrixmultiply, one block of the output per rayon thread.
//!
//! ```
//! use mocap_nn::{Model, ModelConfig, Tape, training_loss, LossWeights};
//! use ndarray::{ArrayD, IxDyn};
//!
//! // The paper's architecture at small widths: 16 frames of 6 values, 2 ratios.
//! let config = ModelConfig { frames: 16, channels: 6, ratios: 2, widths: [4, 6, 8], kernel: 3 };
//! let model = Model::<f64>::new(config, 1);
//! let x = ArrayD::from_shape_fn(IxDyn(&[2, 16, 6]), |i| (i[1] as f64 * 0.3).sin());
//! let z = ArrayD::from_elem(IxDyn(&[2, 2]), 1.3);
//!
//! let mut tape = Tape::new();
//! let vars = model.record(&mut tape, true);
//! let (xv, zv) = (tape.input(x.clone(), false), tape.input(z, false));
//! let (latent, output) = model.forward(&mut tape, &vars, xv, zv);
//! assert_eq!(tape.value(latent).shape(), [2, 2, 8]);
//! assert_eq!(tape.value(output).shape(), [2, 16, 6]);
//!
//! // Train it to reproduce its input: the loss's gradient reaches every parameter.
//! let target = tape.input(x, false);
//! let (loss, _, _) = training_loss(&mut tape, output, target, LossWeights::default());
//! let grads = tape.backward(loss);
//! assert!(vars.params.iter().all(|&p| grads.get(p).is_some()));
//! ```
#![warn(missing_docs)]

mod adam;
mod checkpoint;
mod conv;
mod denoiser;
mod matmul;
mod model;
mod rng;
pub mod safetensors;
mod scalar;
mod tape;
mod train;

pub use adam::{Adam, AdamConfig};
pub use checkpoint::{Checkpoint, FeatureStats};
pub use denoiser::{
    BankBlend, Denoised, Denoiser, DenoiserConfig, DenoiserInputs, DenoiserTraining,
    NOISE_BAND_FROM_HZ, NOISE_HOLD_BANDS_HZ, NOISE_TRIM, RecordedInputs, SPECTRUM_SEGMENT_FRAMES,
    SURE_SEGMENT_FRAMES, mean_joint_distance, noise_covariance, noise_estimate,
    noise_lag_covariances,
};
pub use model::{
    Layer, LayerKind, LossWeights, Model, ModelConfig, ModelVars, Parameters, training_loss,
    training_loss_over_frames,
};
pub use rng::Rng;
pub use scalar::Scalar;
pub use tape::{Gradients, Tape, Var};
pub use train::{
    Batch, Corruption, CosineSchedule, Losses, StepReport, Trainer, TrainingState, WindowSource,
    Windows, evaluate,
};
