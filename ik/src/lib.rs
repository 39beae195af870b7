//! Damped-least-squares inverse kinematics (Buss 2004) on a `mocap_skeleton::Skeleton`.
//!
//! Targets are points of the skeleton (a joint, or an offset in a joint's frame, such as an End
//! Site or a virtual point) with a world position and a weight. Each step solves the weighted,
//! damped normal equations `(J^T W J + lambda^2 I) dq = J^T W e` for a small rotation vector per
//! joint (in the joint's local frame) and, if asked, the root's translation. Rotations are
//! updated as `R <- R exp(dq)`, so every bone keeps its length exactly. With
//! [`Damping::Adaptive`] a step that would raise the residual is refused and retried with more
//! damping, so the residual never grows. Not converging is a result ([`IkReport`]), never NaN.
//!
//! Units are the skeleton's (cm in this project); rotations are `UnitQuaternion<f64>`.
//!
//! [`RigPoser`] puts canonical positions back onto any rig with a joint map (a user's own
//! character): bones turned from the rig's rest pose, ankles and toes planted by leg IK.
//!
//! ```
//! use mocap_ik::{Damping, IkConfig, IkSolver, Target};
//! use mocap_skeleton::{Body, SKELETON_INDEX, joint, nalgebra::{UnitQuaternion, Vector3}};
//!
//! let skeleton = Body::reference().skeleton();
//! let mut translations = skeleton.offsets().to_vec();
//! let mut rotations = vec![UnitQuaternion::identity(); skeleton.len()];
//! let rest = skeleton.rest_positions();
//!
//! // Raise the left hand 20 cm, keep the feet where they are. (The body's skeleton has
//! // helper joints, so canonical joints go through SKELETON_INDEX.)
//! let [hand, left_toe, right_toe] =
//!     [joint::LEFT_HAND, joint::LEFT_TOE, joint::RIGHT_TOE].map(|j| SKELETON_INDEX[j]);
//! let targets = [
//!     Target::joint(hand, rest[hand] + Vector3::new(0.0, 20.0, 0.0), 1.0),
//!     Target::joint(left_toe, rest[left_toe], 1.0),
//!     Target::joint(right_toe, rest[right_toe], 1.0),
//! ];
//! let config = IkConfig {
//!     damping: Damping::Adaptive { initial: 1.0, min: 1e-3, max: 1e6 },
//!     max_iterations: 50,
//!     tolerance: 1e-3,
//!     move_root: false,
//! };
//! let mut solver = IkSolver::new(&skeleton, config);
//! let report = solver.solve(&mut translations, &mut rotations, &targets);
//! assert!(report.converged, "{report:?}");
//! let (positions, _) = skeleton.forward_kinematics(&translations, &rotations);
//! assert!((positions[hand] - targets[0].position).norm() < 1e-3);
//! ```
#![warn(missing_docs)]

mod body;
mod cholesky;
mod motion;
mod onto;
mod rig;
mod solver;

pub use body::{fit_body, fitting_ik};
pub use motion::solve_motion;
pub use onto::{OntoError, OntoFit, OntoResult, OntoRig, RestPose, UpAxis};
pub use rig::{RigPoser, SegmentTurns, TURNED_JOINTS};
pub use solver::{Damping, IkConfig, IkReport, IkSolver, Target};

/// nalgebra, whose types appear in this crate's signatures.
pub use nalgebra;
