//! The retargeting methods end to end, from a clip's baseline to the target body's motion:
//! what `mocap retarget` and `mocap eval` run, for a program to call.
//!
//! A method is chosen by name ([`Method`]): the IK baseline, the refined baseline, the
//! denoised baseline, the paper's prediction (network + kinematic optimizer, Jang et al.
//! 2018), and the network-guided pipeline (the network and the optimizer guided by the
//! baseline, then the steps of [`OutputConfig`]). Every tuned value on the path is a field of
//! [`RetargetConfig`], whose `Default` holds the measured defaults and [`RetargetConfig::paper`]
//! the paper's prediction phase exactly; it serializes, so a TOML file can set any of it.
//!
//! Positions are canonical joints (SPEC.md's 21) in cm at 60 fps, y up; a [`Motion`] is the
//! target body's skeleton with its rotations. Noise is judged by one rule ([`NoiseRule`]).
//!
//! ```
//! use mocap_dataset::retarget_positions_onto;
//! use mocap_pipeline::{Method, RetargetConfig, Retargeter};
//! use mocap_skeleton::{Body, synthetic_walk};
//!
//! // Four seconds of the project's synthetic walk, onto long legs and short arms.
//! let body = Body::reference().scaled(&[0.8, 0.8, 1.3, 1.3, 1.0]);
//! let baseline = retarget_positions_onto(&synthetic_walk(4.0), &body)?;
//! let retargeter = Retargeter {
//!     config: RetargetConfig::with_method(Method::RefinedBaseline),
//!     model: None,
//!     denoiser: None,
//! };
//! let out = retargeter.retarget(&baseline, &body, &|_| {})?;
//! // Every bone of the output is the body's own length.
//! let lengths = body.lengths();
//! for frame in &out.positions {
//!     for (child, parent) in mocap_skeleton::PARENTS.iter().enumerate() {
//!         if let Some(parent) = *parent {
//!             let length = (frame[child] - frame[parent]).norm();
//!             assert!((length - lengths[child]).abs() < 1e-6);
//!         }
//!     }
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! From files, with a trained model, as `mocap retarget --model` does (the crate's
//! `retarget_with_model` example runs this):
//!
//! ```no_run
//! use mocap_pipeline::{Method, RetargetConfig, Retargeter, SourceOptions, TrainedModel, source_baseline};
//! use mocap_skeleton::{Body, MappedClip, symmetric_ratios};
//!
//! let clip = MappedClip::read("walk.bvh", None)?; // any humanoid rig; its joint map is guessed
//! let body = Body::reference().scaled(&symmetric_ratios(0.8, 1.3, 1.0)); // arms, legs, spine
//! let baseline = source_baseline(&clip, "walk.bvh", &body, &SourceOptions::default())?;
//! let model = TrainedModel::load("model.safetensors".as_ref())?;
//! let config = RetargetConfig::with_method(Method::NetworkGuided); // or RetargetConfig::paper()
//! let retargeter = Retargeter { config, model: Some(&model), denoiser: None };
//! let out = retargeter.retarget(&baseline, &body, &|progress| eprintln!("{progress:?}"))?;
//! let motion = out.motion.resample_frames(clip.motion.fps(), clip.motion.frame_count());
//! mocap_io::write_atomically("out.bvh".as_ref(), motion.to_bvh(1.0).to_text().as_bytes())?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

mod cleaned;
mod config;
mod error;
mod evaluate;
mod guide;
mod inspect;
mod jitter;
mod model;
mod noise;
mod predict;
mod retarget;
mod steps;
mod training;

pub use cleaned::{
    DenoiseReport, cleaned_baseline, denoise_positions, denoised_baseline, filtered_baseline,
};
pub use config::{
    GuideChoice, Method, NoiseRule, OptimizerConfig, OutputConfig, RetargetConfig, RootPath,
    SolverChoice, check_cutoff,
};
pub use error::PipelineError;
pub use evaluate::{
    ClipEval, EvalNoise, Evaluator, ROWS, Stages, evaluate_clip, measure_stages, network_share,
    overall, table,
};
pub use inspect::{
    ClipReport, LoadedClip, MapOrigin, OwnedPose, UnmappedReport, pose_of, positions_csv,
};
pub use jitter::jittered;
pub use model::{JOINT_CHANNELS, TrainedModel, load_denoiser};
pub use noise::SourceNoise;
pub use predict::{OptimizerSummary, Prediction, Progress, predict, refined_baseline};
pub use retarget::{FeetReport, Retargeted, Retargeter, SourceOptions, source_baseline};
pub use training::{
    DenoiserValidation, JointWindows, LOSS_CSV_HEADER, SmallModel, Split, StreamedRows,
    ValidationLosses, check_leave_out, curve_in_current_columns, denoiser_epoch, feature_stats,
    fit_denoiser_filters, input_noise, joint_windows, loss_csv_line, model_config, open_datasets,
    split, train_small_model, validate, validate_denoiser,
};

pub use mocap_skeleton::Motion;
