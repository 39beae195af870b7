//! Skeletons, motions and the canonical body of the retargeting pipeline.
//!
//! - [`Skeleton`] and [`Motion`]: any BVH rig and its frames, to and from [`mocap_io::Bvh`],
//!   with forward kinematics and resampling (translations linearly, rotations by slerp).
//! - The canonical 21-joint body ([`JOINT_NAMES`], [`PARENTS`]), [`JointMap`]s that place it on
//!   a rig (built-in `cmu`, `cmu-3dsmax`, `cmu21`, `bandai`; TOML files; a guess from names),
//!   and [`Body`]: bone lengths, the five [`BoneGroup`] ratios, T-poses and the reference body.
//! - [`MappedClip`]: a BVH read onto the canonical body in one step (map given or guessed).
//! - The paper's 69 values per frame ([`features`], [`positions_from_features`]) and foot
//!   contacts ([`foot_contacts`]).
//!
//! Conventions (SPEC.md): Y up, right-handed, centimetres once a map's unit is applied; a
//! character faces +Z with its left at +X. A joint's local rotation is the product of its BVH
//! rotation channels in the order listed (`Zrotation Xrotation Yrotation` is Rz * Rx * Ry),
//! held as `UnitQuaternion<f64>`. Position channels replace the joint's offset.
//!
//! ```
//! use mocap_io::Bvh;
//! use mocap_skeleton::{Body, JointMap, Motion, features, positions_from_features};
//!
//! // A motion of the reference body itself, written as BVH and read back as any clip is.
//! let body = Body::reference();
//! let skeleton = body.skeleton();
//! let frames = 3;
//! let mut translations = Vec::new();
//! for f in 0..frames {
//!     let mut t = skeleton.offsets().to_vec();
//!     t[0].z += f as f64; // one centimetre forward per frame
//!     translations.extend(t);
//! }
//! let rotations = vec![nalgebra::UnitQuaternion::identity(); frames * skeleton.len()];
//! let bvh = Motion::new(skeleton, 60.0, translations, rotations).to_bvh(1.0);
//! let text = bvh.to_text();
//!
//! let clip = Motion::from_bvh(&Bvh::parse(&text)?, 1.0)?;
//! let map = JointMap::guess(clip.skeleton())?;
//! let positions = map.resolve(clip.skeleton())?.motion_positions(&clip);
//! // Bone lengths are the body's.
//! let left_shin = (positions[0][3] - positions[0][2]).norm();
//! assert!((left_shin - body.length(3)).abs() < 1e-9);
//!
//! let values = features(&positions);
//! assert_eq!(values[0].len(), 69);
//! let (rebuilt, _) = positions_from_features(&values);
//! // The walk forward comes back (rebuilt from the origin, facing +Z).
//! assert!(((rebuilt[2][0] - rebuilt[0][0]).norm() - 2.0).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

mod canonical;
mod clip;
mod contacts;
mod error;
mod euler;
mod features;
mod guess;
mod joint_map;
mod motion;
mod skeleton;
mod synthetic;

/// Random bodies, skeletons and poses for property tests (feature `proptest`).
#[cfg(feature = "proptest")]
pub mod strategies;

pub use canonical::{
    Body, BoneGroup, CONTACT_JOINTS, JOINT_COUNT, JOINT_NAMES, PARENTS, Positions, Ratios,
    SKELETON_INDEX, SKELETON_JOINT_COUNT, body_positions, canonical_index, joint, mirror_positions,
    symmetric_ratios,
};
pub use clip::MappedClip;
pub use contacts::{
    CONTACT_HEIGHT_CM, CONTACT_NAMES, CONTACT_STEP_CM, FLOOR_SMOOTHING_FRAMES, centred_means,
    floor_height, foot_contacts, lowest_average_height,
};
pub use error::{MissingJoint, SkeletonError};
pub use features::{
    FACING_SIGMA, FEATURE_COUNT, FeatureFrame, REFERENCE_SIGMA, Trajectory, VELOCITY_X, VELOCITY_Z,
    YAW_VELOCITY, features, features_with_trajectory, gaussian_smooth, positions_from_features,
    trajectory,
};
pub use guess::{MapDraft, Pose};
pub use joint_map::{JointMap, MappedPoint, ResolvedMap, SourcePoint, Unit, estimate_unit};
pub use motion::{JUMP_TURN_RADIANS, Motion};
pub use skeleton::Skeleton;
pub use synthetic::synthetic_walk;

/// nalgebra, whose types appear in this crate's signatures.
pub use nalgebra;
