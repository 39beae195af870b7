//! Small models and motions the latent optimizer's tests share.

#![allow(dead_code)]

use mocap_nn::{FeatureStats, ModelConfig};
use mocap_skeleton::nalgebra::{Rotation3, Vector3};
use mocap_skeleton::{Body, FEATURE_COUNT, Positions, features};

/// A network small enough to check by central differences (8 frames, widths 3, 4, 5).
pub(crate) fn tiny() -> ModelConfig {
    ModelConfig {
        frames: 8,
        channels: FEATURE_COUNT,
        ratios: 5,
        widths: [3, 4, 5],
        kernel: 3,
    }
}

/// A body's T-pose walking forward and turning, feet lifted 1 cm above the floor.
pub(crate) fn moving_tpose(body: &Body, frames: usize) -> Vec<Positions> {
    let pose = body.tpose();
    let lowest = pose.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    (0..frames)
        .map(|t| {
            let turn = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.01 * t as f64);
            let shift = Vector3::new(0.5 * t as f64, 1.0 - lowest, 0.3 * t as f64);
            pose.map(|p| turn * p + shift)
        })
        .collect()
}

/// The mean features of the reference body's moving T-pose over 16 frames.
pub(crate) fn moving_features_mean() -> Vec<f32> {
    let f = features(&moving_tpose(&Body::reference(), 16));
    (0..FEATURE_COUNT)
        .map(|c| (f.iter().map(|r| r[c]).sum::<f64>() / 16.0) as f32)
        .collect()
}

/// Statistics that put an untrained network's output near a moving T-pose.
pub(crate) fn moving_stats() -> FeatureStats {
    FeatureStats {
        x_mean: vec![0.0; FEATURE_COUNT],
        x_std: vec![10.0; FEATURE_COUNT],
        y_mean: moving_features_mean(),
        y_std: vec![5.0; FEATURE_COUNT],
    }
}
