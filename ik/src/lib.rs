//! Damped-least-squares inverse kinematics (Buss 2004) for motion retargeting (not built yet).
//!
//! This crate will hold full-body IK on a `mocap_skeleton::Skeleton`: weighted position targets
//! for any joint, End Site or virtual point, fixed and adaptive damping, and whole-motion solves
//! warm-started frame by frame, each returning `{ residual, iterations, converged }`.
