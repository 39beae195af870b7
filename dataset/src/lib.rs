//! Training data for motion retargeting: the paper's Section 2 on real clips.
//!
//! - [`normalize`]: a clip (canonical joint positions at 60 fps, cm) onto the reference body:
//!   weighted Procrustes between the T-poses gives the scale alpha, then IK fits the reference
//!   body to the alpha-scaled positions, all 21 joints, warm-started frame by frame. Capture
//!   noise is reckoned with: the floor is [`capture_floor`] (the lowest foot height, less what
//!   the noise's dips take from it) and each bone loses the length noise adds to it; a clip
//!   cleaned of noise is put on the reference body with its noisy clip's [`Grounding`]
//!   ([`normalize_on`], [`retarget_cleaned_onto`]).
//! - [`augment`]: the normalized motion on the reference body scaled by five bone ratios,
//!   rotations copied, root scaled by the leg ratio, leg IK keeping contact feet planted and
//!   above the floor. [`retarget_baseline`] chains both for any rig: the baseline retargeter.
//! - [`prepare_clip`] and [`DatasetWriter`]: windows of the 69 features (X source, Y per body,
//!   Z ratios, F contacts) written as `.npy` files with their statistics and a manifest;
//!   [`Dataset::open`] reads such a folder back a row at a time.
//!
//! Units: centimetres, Y up, floor at y = 0, 60 fps.
//!
//! ```
//! use mocap_dataset::retarget_baseline;
//! use mocap_skeleton::{Body, JointMap, Motion, symmetric_ratios, nalgebra::UnitQuaternion};
//!
//! // A second of the reference body standing in its T-pose, as a clip of any rig would come.
//! let skeleton = Body::reference().skeleton();
//! let frames = 60;
//! let translations = (0..frames).flat_map(|_| skeleton.offsets().to_vec()).collect();
//! let rotations = vec![UnitQuaternion::identity(); frames * skeleton.len()];
//! let clip = Motion::new(skeleton.clone(), 60.0, translations, rotations);
//!
//! let map = JointMap::guess(clip.skeleton())?;
//! let long_legs = symmetric_ratios(1.0, 1.3, 1.0);
//! let result = retarget_baseline(&clip, &map, &long_legs)?;
//! // The target body's legs are 1.3 times the reference's, and its hips stand higher.
//! let body = &result.retargeted.body;
//! assert!((body.length(2) / Body::reference().length(2) - 1.3).abs() < 1e-12);
//! assert!(result.retargeted.positions[0][0].y > result.normalized.positions[0][0].y);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

mod augment;
mod clips;
mod error;
pub mod filter;
mod floor;
mod hash;
pub mod measures;
mod moments;
mod normalize;
pub mod npy;
mod plant;
mod prepare;
mod read;

pub use augment::{
    Baseline, augment, augment_onto, copy_onto, copy_to_body, retarget_baseline,
    retarget_baseline_onto, retarget_cleaned_onto, retarget_positions_onto,
};
pub use clips::{PreparedFile, collect_clips, name_below_inputs, prepare_file};
pub use error::DatasetError;
pub use floor::{
    FLOOR_BIAS_DRAWS, STAND_IN_HALF_WIDTHS, STAND_IN_INTERVAL, capture_floor, stand_in,
};
pub use hash::name_hash;
pub use moments::Moments;
pub use normalize::{
    Grounding, NORMALIZE_HIPS_WEIGHT, NORMALIZE_WEIGHTS, Normalized, floor_and_scale, normalize,
    normalize_on,
};
pub use plant::{
    Augmented, CONTACT_BLEND_FRAMES, PLANT_CREEP_CM, PLANT_DROP_CM, PLANT_PITCH_CM,
    PLANT_PITCH_FOLLOW_HZ, leg_ik, plant_feet, plant_feet_rolling_at,
};
pub use prepare::{
    ClipWindows, DatasetConfig, DatasetSummary, DatasetWriter, FORMAT, FootSummary, IkSummary,
    is_validation, prepare_clip, prepare_positions, remove_partial_outputs, shard_of,
    training_ratios,
};
pub use read::{Dataset, Statistics, pooled_statistics};
