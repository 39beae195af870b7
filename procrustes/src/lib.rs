//! Weighted Procrustes alignment for motion retargeting (not built yet).
//!
//! This crate will hold the paper's two-step scaling (Sorkine 2009): the weighted rigid
//! transform (R, t) minimizing `sum w_j |(R p_j + t) - q_j|^2`, then the scale `alpha`
//! minimizing `sum w_j |alpha R (p_j + t) - q_j|^2`, and the closed-form weighted similarity
//! (Umeyama) for comparison, on plain nalgebra points.
