//! The 69 values per frame of the paper (Holden et al. 2016's representation), and back.
//!
//! Per frame: 22 points x 3 (point 0 the reference point, always zero; points 1..21 the
//! canonical joints relative to it in its facing frame, y the height above the floor), then
//! the reference point's velocity x and z (in the next frame's facing frame) and the yaw
//! velocity (radians) from this frame's facing to the next one. Input positions are in cm,
//! Y up, at the pipeline's 60 fps, with the floor at y = 0.

use nalgebra::{Rotation3, Vector3};

use crate::canonical::{Positions, joint};

/// Values per frame.
pub const FEATURE_COUNT: usize = 69;
/// Index of the reference point's x velocity within a frame's features.
pub const VELOCITY_X: usize = 66;
/// Index of the reference point's z velocity.
pub const VELOCITY_Z: usize = 67;
/// Index of the yaw velocity (radians per frame).
pub const YAW_VELOCITY: usize = 68;

/// Smoothing of the reference point (frames, Gaussian sigma).
pub const REFERENCE_SIGMA: f64 = 3.0;
/// Smoothing of the facing direction (frames, Gaussian sigma).
pub const FACING_SIGMA: f64 = 20.0;

/// One frame's features.
pub type FeatureFrame = [f64; FEATURE_COUNT];

/// The reference point (on the floor) and facing angle of every frame.
///
/// The facing angle is the yaw of the character's forward direction from +Z towards +X.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Reference point per frame (y = 0).
    pub points: Vec<Vector3<f64>>,
    /// Facing angle per frame (radians).
    pub facing: Vec<f64>,
}

/// Gaussian smoothing along time, with the edges held (scipy's `mode='nearest'`) and the
/// kernel cut at four sigma, as Holden's preprocessing does.
pub fn gaussian_smooth(values: &[f64], sigma: f64) -> Vec<f64> {
    if values.is_empty() || sigma <= 0.0 {
        return values.to_vec();
    }
    let radius = (4.0 * sigma + 0.5) as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp())
        .collect();
    let total: f64 = kernel.iter().sum();
    let last = values.len() as isize - 1;
    (0..values.len() as isize)
        .map(|t| {
            kernel
                .iter()
                .zip(-radius..=radius)
                .map(|(w, i)| w * values[(t + i).clamp(0, last) as usize])
                .sum::<f64>()
                / total
        })
        .collect()
}

/// Rotation about +Y by `angle` radians (right-handed: +Z turns towards +X).
fn yaw(angle: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), angle)
}

fn wrap_angle(angle: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    (angle + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI
}

/// The smoothed reference point and facing of every frame (SPEC.md): the Hips on the floor
/// (sigma 3 frames), and the horizontal normal of the hips-plus-shoulders across vector
/// (sigma 20 frames).
pub fn trajectory(frames: &[Positions]) -> Trajectory {
    let hips_x: Vec<f64> = frames.iter().map(|p| p[joint::HIPS].x).collect();
    let hips_z: Vec<f64> = frames.iter().map(|p| p[joint::HIPS].z).collect();
    let (x, z) = (
        gaussian_smooth(&hips_x, REFERENCE_SIGMA),
        gaussian_smooth(&hips_z, REFERENCE_SIGMA),
    );
    // The character's left minus its right; forward = across x up, so left = +X faces +Z.
    let forward: Vec<Vector3<f64>> = frames
        .iter()
        .map(|p| {
            let across = (p[joint::LEFT_UP_LEG] - p[joint::RIGHT_UP_LEG])
                + (p[joint::LEFT_ARM] - p[joint::RIGHT_ARM]);
            across.cross(&Vector3::y())
        })
        .collect();
    let fx = gaussian_smooth(
        &forward.iter().map(|f| f.x).collect::<Vec<_>>(),
        FACING_SIGMA,
    );
    let fz = gaussian_smooth(
        &forward.iter().map(|f| f.z).collect::<Vec<_>>(),
        FACING_SIGMA,
    );
    let mut facing = Vec::with_capacity(frames.len());
    for (t, (&fx, &fz)) in fx.iter().zip(&fz).enumerate() {
        // A body lying flat has no horizontal forward: keep the previous facing.
        let angle = if fx.hypot(fz) > 1e-9 {
            fx.atan2(fz)
        } else if t > 0 {
            facing[t - 1]
        } else {
            0.0
        };
        facing.push(angle);
    }
    Trajectory {
        points: x
            .iter()
            .zip(&z)
            .map(|(&x, &z)| Vector3::new(x, 0.0, z))
            .collect(),
        facing,
    }
}

/// Features of every frame, with the reference point and facing from [`trajectory`].
pub fn features(frames: &[Positions]) -> Vec<FeatureFrame> {
    features_with_trajectory(frames, &trajectory(frames))
}

/// Features of every frame relative to a given trajectory. The last frame, which has no next
/// one, repeats the velocities of the one before.
pub fn features_with_trajectory(
    frames: &[Positions],
    trajectory: &Trajectory,
) -> Vec<FeatureFrame> {
    assert_eq!(
        frames.len(),
        trajectory.points.len(),
        "one trajectory point per frame"
    );
    let n = frames.len();
    let mut out = Vec::with_capacity(n);
    for (t, positions) in frames.iter().enumerate() {
        let mut f = [0.0; FEATURE_COUNT];
        let to_local = yaw(-trajectory.facing[t]);
        for (j, p) in positions.iter().enumerate() {
            let local = to_local * (p - trajectory.points[t]);
            f[3 * (j + 1)..3 * (j + 2)].copy_from_slice(local.as_slice());
        }
        if n > 1 {
            let (a, b) = if t + 1 < n { (t, t + 1) } else { (t - 1, t) };
            let step = yaw(-trajectory.facing[b]) * (trajectory.points[b] - trajectory.points[a]);
            f[VELOCITY_X] = step.x;
            f[VELOCITY_Z] = step.z;
            f[YAW_VELOCITY] = wrap_angle(trajectory.facing[b] - trajectory.facing[a]);
        }
        out.push(f);
    }
    out
}

/// World positions from features, integrating the velocities from the origin facing +Z. The
/// result equals the original positions up to the first frame's reference point and facing
/// (a rotation about Y and a horizontal translation). Also returns the rebuilt trajectory, so
/// that [`features_with_trajectory`] gives the same features back.
pub fn positions_from_features(features: &[FeatureFrame]) -> (Vec<Positions>, Trajectory) {
    let mut point = Vector3::zeros();
    let mut facing = 0.0;
    let mut frames = Vec::with_capacity(features.len());
    let mut trajectory = Trajectory {
        points: Vec::with_capacity(features.len()),
        facing: Vec::with_capacity(features.len()),
    };
    for f in features {
        let to_world = yaw(facing);
        frames.push(std::array::from_fn(|j| {
            let local = Vector3::new(f[3 * (j + 1)], f[3 * (j + 1) + 1], f[3 * (j + 1) + 2]);
            to_world * local + point
        }));
        trajectory.points.push(point);
        trajectory.facing.push(facing);
        facing += f[YAW_VELOCITY];
        point += yaw(facing) * Vector3::new(f[VELOCITY_X], 0.0, f[VELOCITY_Z]);
    }
    (frames, trajectory)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_keeps_constants_and_averages_steps() {
        let flat = gaussian_smooth(&[2.0; 50], 3.0);
        assert!(flat.iter().all(|v| (v - 2.0).abs() < 1e-12));
        let step: Vec<f64> = (0..100).map(|i| if i < 50 { 0.0 } else { 1.0 }).collect();
        let smooth = gaussian_smooth(&step, 3.0);
        assert!(
            (smooth[49] + smooth[50] - 1.0).abs() < 1e-12,
            "symmetric around the step"
        );
        assert!(smooth[40] < 1e-3 && smooth[60] > 1.0 - 1e-3);
    }

    #[test]
    fn wraps_angles_into_minus_pi_to_pi() {
        assert!(
            (wrap_angle(3.0 * std::f64::consts::PI / 2.0) + std::f64::consts::FRAC_PI_2).abs()
                < 1e-12
        );
        assert!((wrap_angle(-0.25) + 0.25).abs() < 1e-15);
    }
}
