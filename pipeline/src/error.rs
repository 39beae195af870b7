//! The one error type of this crate.

use std::path::PathBuf;

/// Why a clip could not be retargeted, or a model or denoiser could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// A configuration value cannot be used; `field` is its path in the TOML file
    /// (`output.posture_hz`).
    #[error("{field} {why}")]
    Config {
        /// The field, as a TOML file names it.
        field: String,
        /// What is wrong with its value.
        why: String,
    },
    /// The method needs a trained network and none was given.
    #[error("the {0} method needs a trained model (a `train` checkpoint)")]
    NoModel(&'static str),
    /// The method needs a denoiser and none was given.
    #[error("the {0} method needs a denoiser (a `train-denoiser` file)")]
    NoDenoiser(&'static str),
    /// A checkpoint or denoiser file could not be read.
    #[error("reading {what} {}", path.display())]
    Read {
        /// "the model" or "the denoiser".
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        source: mocap_nn::safetensors::SafetensorsError,
    },
    /// A checkpoint or denoiser file was read but does not fit retargeting.
    #[error("{}: {why}", path.display())]
    Unfit {
        /// The file.
        path: PathBuf,
        /// What does not fit.
        why: String,
    },
    /// The baseline or a cleaned baseline failed.
    #[error(transparent)]
    Dataset(#[from] mocap_dataset::DatasetError),
    /// The kinematic optimizer failed.
    #[error(transparent)]
    Optimize(#[from] mocap_latent_opt::OptimizeError),
    /// Datasets cannot be trained on as given (their shapes differ, a `--leave-out` names no
    /// clip); the message names the folder or the text.
    #[error("{0}")]
    Training(String),
}
