//! Training data for motion retargeting (not built yet).
//!
//! This crate will normalize clips to the reference body (Procrustes scale, then IK), augment
//! them to 27 bodies by bone ratios (the IK baseline retargeter), cut 240-frame windows of the
//! 69-value features, and write `.npy` datasets with their statistics and a manifest.
