//! The trained network and the denoiser, read from their files and checked to fit retargeting.

use std::path::Path;

use mocap_nn::{Checkpoint, Denoiser, FeatureStats, Model};
use mocap_skeleton::FEATURE_COUNT;

use crate::error::PipelineError;

/// The joints' channels of a feature frame, what the denoiser cleans: points 1 to 21 (point
/// 0, the reference point, is always zero, and the velocities are the path's).
pub const JOINT_CHANNELS: std::ops::Range<usize> = 3..3 + 3 * mocap_skeleton::JOINT_COUNT;

/// A trained network with the statistics of its data (`train`'s checkpoint).
#[derive(Debug)]
pub struct TrainedModel {
    /// The network (SPEC.md's, Table 1 of the paper at the checkpoint's widths).
    pub model: Model<f32>,
    /// Means and deviations of its inputs and outputs.
    pub stats: FeatureStats,
}

impl TrainedModel {
    /// Reads a checkpoint written by `train` (`.safetensors`), checking that it predicts
    /// SPEC.md's 69 values from 5 ratios and carries its feature statistics.
    pub fn load(path: &Path) -> Result<TrainedModel, PipelineError> {
        let checkpoint = Checkpoint::load_weights(path).map_err(|source| PipelineError::Read {
            what: "the model",
            path: path.to_path_buf(),
            source,
        })?;
        let unfit = |why: String| PipelineError::Unfit {
            path: path.to_path_buf(),
            why,
        };
        let Some(stats) = checkpoint.stats else {
            return Err(unfit(
                "no feature statistics: it was not written by `train`".into(),
            ));
        };
        let config = &checkpoint.model.config;
        if config.channels != FEATURE_COUNT || config.ratios != 5 {
            return Err(unfit(format!(
                "predicts {} values from {} ratios; retargeting needs {FEATURE_COUNT} from 5",
                config.channels, config.ratios
            )));
        }
        Ok(TrainedModel {
            model: checkpoint.model,
            stats,
        })
    }
}

/// Reads a denoiser written by `train-denoiser`, checking that it cleans the 63 joint
/// channels of SPEC.md's features.
pub fn load_denoiser(path: &Path) -> Result<Denoiser<f32>, PipelineError> {
    let (model, _) = Denoiser::load(path).map_err(|source| PipelineError::Read {
        what: "the denoiser",
        path: path.to_path_buf(),
        source,
    })?;
    if model.config.channels != JOINT_CHANNELS.len() {
        return Err(PipelineError::Unfit {
            path: path.to_path_buf(),
            why: format!(
                "a denoiser of {} channels; clips have {}",
                model.config.channels,
                JOINT_CHANNELS.len()
            ),
        });
    }
    Ok(model)
}
