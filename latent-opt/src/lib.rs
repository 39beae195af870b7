//! The kinematic optimizer of Jang et al. 2018, Section 3.2: the network's first answer bends
//! bones and slides feet; optimizing the decoder's input with the weights frozen fixes that
//! while staying on the motion manifold the decoder learned.
//!
//! - [`KinematicObjective`]: `5 f_b + 5 f_f + 0.5 f_t` on world positions rebuilt from the
//!   de-standardized features (velocities integrated), with its exact gradient; optionally
//!   (not in the paper) a pose term towards a guide, such as the IK baseline's answer, and
//!   the feet held on the guide's path ([`Inputs`], [`TrajectoryReference::Guide`]).
//! - [`LatentProblem`]: the frozen decoder followed by the objective, as argmin's
//!   `CostFunction` and `Gradient` over the flattened latent code.
//! - [`optimize_latent`]: argmin's L-BFGS with More-Thuente line search (or conjugate
//!   gradient, steepest descent, plain Adam: [`Solver`]), with a [`Report`].
//! - [`retarget_window`], [`retarget_clip`]: the whole prediction, for one window or for a
//!   clip of any length (overlapping windows, cross-faded).
//!
//! ```
//! use mocap_latent_opt::{Inputs, OptimizeOptions, retarget_window};
//! use mocap_nn::{FeatureStats, Model, ModelConfig};
//! use mocap_skeleton::{Body, features, symmetric_ratios};
//!
//! // An untrained network at tiny widths, and a second of the reference body standing still.
//! let config = ModelConfig { frames: 16, channels: 69, ratios: 5, widths: [4, 4, 4], kernel: 3 };
//! let model = Model::<f64>::new(config, 0);
//! let stats = FeatureStats { x_mean: vec![0.0; 69], x_std: vec![1.0; 69], y_mean: vec![0.0; 69], y_std: vec![10.0; 69] };
//! let pose = Body::reference().tpose();
//! let source = features(&vec![pose; 16]);
//! let contacts = vec![[true; 4]; 16];
//!
//! let options = OptimizeOptions { max_iterations: 20, ..OptimizeOptions::default() };
//! let inputs = Inputs::new(&source, &contacts);
//! let result = retarget_window(&model, &stats, inputs, &symmetric_ratios(1.0, 1.3, 1.0), &options)?;
//! // Whatever the untrained network said, the optimizer brought it closer to the body.
//! assert!(result.report.after.total < result.report.before.total);
//! assert!(result.report.after.bones < result.report.before.bones);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

mod objective;
mod optimize;
mod problem;
mod window;

pub use objective::{KinematicObjective, ObjectiveWeights, Terms};
pub use optimize::{
    LatentInit, OptimizeError, OptimizeOptions, Report, Solver, TrajectoryReference,
    optimize_latent,
};
pub use problem::LatentProblem;
pub use window::{ClipResult, Inputs, WindowResult, retarget_clip, retarget_window, window_starts};
