//! The quality measures of a retargeted motion (SPEC.md, "Measures of quality").

use mocap_skeleton::nalgebra::Vector3;
use mocap_skeleton::{Body, CONTACT_JOINTS, JOINT_COUNT, PARENTS, Positions, joint};
use serde::Serialize;

/// What a retargeted motion gets right and wrong, each over the frames it was computed on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Measures {
    /// Frames measured (at `fps`).
    pub frames: usize,
    /// Mean over frames and the 20 bones of |l - l_target| / l_target, %.
    pub bone_error_mean_percent: f64,
    /// The largest such error, %.
    pub bone_error_max_percent: f64,
    /// Mean horizontal speed of feet the source has in contact, cm/s.
    pub foot_skating_cm_per_s: f64,
    /// Mean depth under the floor (y < 0) of the four foot points over all frames, cm.
    pub floor_penetration_cm: f64,
    /// Mean distance between the root's horizontal velocity and the reference trajectory's
    /// (the source's, scaled by the legs), cm per frame.
    pub trajectory_error_cm_per_frame: f64,
    /// Mean joint distance to the comparison motion (the baseline's), cm; absent without one.
    pub position_error_cm: Option<f64>,
    /// Mean squared joint distance to it over the body's height squared (SAN's MSE / h²).
    pub position_mse_over_height2: Option<f64>,
    /// Mean joint distance to the baseline on the clean source, cm, where the motion was
    /// retargeted from a corrupted one (`eval --jitter`); absent otherwise.
    pub clean_position_error_cm: Option<f64>,
    /// Mean magnitude of the joints' third difference times fps³, cm/s³.
    pub jerk_cm_per_s3: f64,
    /// How abruptly feet leave the floor: the mean, over the source's lift-offs (a foot point
    /// in contact on one frame and not on the next), of that point's largest acceleration
    /// from its last contact frame to [`LIFT_OFF_FRAMES`] after it, cm/s². A planting that
    /// holds a foot the motion has begun to lift and then lets go of it shows here as a jump
    /// to the motion's speed in one frame; the skating measure, over contact frames, misses it.
    pub lift_off_acceleration_cm_per_s2: f64,
}

/// The frames after a lift-off over which [`Measures::lift_off_acceleration_cm_per_s2`] looks
/// for the largest acceleration.
pub const LIFT_OFF_FRAMES: usize = 4;

/// The inputs every measure needs besides the motion.
#[derive(Debug, Clone, Copy)]
pub struct MeasureContext<'a> {
    /// The target body (its bone lengths are the target).
    pub body: &'a Body,
    /// The source's contacts per frame (left heel, left toe, right heel, right toe).
    pub contacts: &'a [[bool; 4]],
    /// The root's horizontal velocity to follow, per frame (cm per frame; the last frame's
    /// is not used).
    pub root_velocity: &'a [Vector3<f64>],
    /// Frames per second.
    pub fps: f64,
}

/// The source's root velocity per frame, horizontal, scaled by `scale` (the leg ratio).
pub fn root_velocity(positions: &[Positions], scale: f64) -> Vec<Vector3<f64>> {
    (0..positions.len())
        .map(|t| {
            let next = positions.get(t + 1).unwrap_or(&positions[t]);
            let d = next[joint::HIPS] - positions[t][joint::HIPS];
            Vector3::new(d.x, 0.0, d.z) * scale
        })
        .collect()
}

/// Measures `positions` (canonical joints per frame, cm) in `context`, against `comparison`
/// when given (same frame count).
pub fn measure(
    positions: &[Positions],
    context: &MeasureContext<'_>,
    comparison: Option<&[Positions]>,
) -> Measures {
    let frames = positions.len();
    let mut m = Measures {
        frames,
        ..Measures::default()
    };
    if frames == 0 {
        return m;
    }
    let lengths = context.body.lengths();
    let (mut sum, mut count) = (0.0, 0usize);
    for frame in positions {
        for j in 1..JOINT_COUNT {
            let parent = PARENTS[j].expect("only the root has none");
            let error = ((frame[j] - frame[parent]).norm() - lengths[j]).abs() / lengths[j] * 100.0;
            sum += error;
            count += 1;
            m.bone_error_max_percent = m.bone_error_max_percent.max(error);
        }
    }
    m.bone_error_mean_percent = sum / count as f64;

    let (mut speed, mut contacts) = (0.0, 0usize);
    let mut depth = 0.0;
    for t in 0..frames {
        for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
            depth += (-positions[t][j].y).max(0.0);
            if t + 1 < frames && context.contacts.get(t).is_some_and(|c| c[k]) {
                let d = positions[t + 1][j] - positions[t][j];
                speed += d.x.hypot(d.z) * context.fps;
                contacts += 1;
            }
        }
    }
    m.foot_skating_cm_per_s = if contacts > 0 {
        speed / contacts as f64
    } else {
        0.0
    };
    m.floor_penetration_cm = depth / (frames * CONTACT_JOINTS.len()) as f64;

    let steps = frames.saturating_sub(1).min(context.root_velocity.len());
    if steps > 0 {
        let mut error = 0.0;
        for t in 0..steps {
            let d = positions[t + 1][joint::HIPS] - positions[t][joint::HIPS];
            error += (Vector3::new(d.x, 0.0, d.z) - context.root_velocity[t]).norm();
        }
        m.trajectory_error_cm_per_frame = error / steps as f64;
    }

    if let Some(other) = comparison {
        let n = frames.min(other.len());
        let height = body_height(context.body);
        let (mut distance, mut squared) = (0.0, 0.0);
        for t in 0..n {
            for j in 0..JOINT_COUNT {
                let d = (positions[t][j] - other[t][j]).norm();
                distance += d;
                squared += d * d;
            }
        }
        let values = (n * JOINT_COUNT).max(1) as f64;
        m.position_error_cm = Some(distance / values);
        m.position_mse_over_height2 = Some(squared / values / (height * height));
    }

    if frames >= 4 {
        let mut jerk = 0.0;
        for t in 0..frames - 3 {
            for j in 0..JOINT_COUNT {
                let third = positions[t + 3][j] - 3.0 * positions[t + 2][j]
                    + 3.0 * positions[t + 1][j]
                    - positions[t][j];
                jerk += third.norm();
            }
        }
        m.jerk_cm_per_s3 = jerk / ((frames - 3) * JOINT_COUNT) as f64 * context.fps.powi(3);
    }
    m.lift_off_acceleration_cm_per_s2 = lift_off_acceleration(positions, context);
    m
}

/// [`Measures::lift_off_acceleration_cm_per_s2`]: each lift-off at frame `t` (last contact)
/// looks at the second differences centred on `t` to `t + LIFT_OFF_FRAMES`, those the clip
/// holds.
fn lift_off_acceleration(positions: &[Positions], context: &MeasureContext<'_>) -> f64 {
    let frames = positions.len().min(context.contacts.len());
    let (mut sum, mut count) = (0.0, 0usize);
    for t in 1..frames.saturating_sub(1) {
        for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
            let lifts = context.contacts[t][k] && !context.contacts[t + 1][k];
            if !lifts {
                continue;
            }
            let largest = (t..=(t + LIFT_OFF_FRAMES).min(frames - 2))
                .map(|c| (positions[c + 1][j] - 2.0 * positions[c][j] + positions[c - 1][j]).norm())
                .fold(0.0, f64::max);
            sum += largest * context.fps * context.fps;
            count += 1;
        }
    }
    if count > 0 { sum / count as f64 } else { 0.0 }
}

/// Mean distance between the joints of two motions (cm), over their common frames.
pub fn mean_joint_distance(a: &[Positions], b: &[Positions]) -> f64 {
    let n = a.len().min(b.len());
    let total: f64 = a[..n]
        .iter()
        .zip(&b[..n])
        .map(|(p, q)| p.iter().zip(q).map(|(x, y)| (x - y).norm()).sum::<f64>())
        .sum();
    total / (n * JOINT_COUNT).max(1) as f64
}

/// The height of a body standing in its T-pose, cm: from the lowest foot point to the Head
/// joint (the canonical body has no head top; CMU's Head joint sits at the skull's base, so
/// this is about 0.8 of the standing height).
pub fn body_height(body: &Body) -> f64 {
    let pose = body.tpose();
    let top = pose.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
    let bottom = pose.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    top - bottom
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_still_body_of_its_own_lengths_scores_zero_and_errors_are_seen() {
        let body = Body::reference();
        let pose = body.tpose().map(|p| p + Vector3::new(0.0, 100.0, 0.0));
        let still = vec![pose; 30];
        let contacts = vec![[true; 4]; 30];
        let velocity = vec![Vector3::zeros(); 30];
        let context = MeasureContext {
            body: &body,
            contacts: &contacts,
            root_velocity: &velocity,
            fps: 60.0,
        };
        let m = measure(&still, &context, Some(&still));
        assert!(m.bone_error_max_percent < 1e-9, "{m:?}");
        assert!(m.foot_skating_cm_per_s.abs() < 1e-12);
        assert!(m.floor_penetration_cm.abs() < 1e-12);
        assert!(m.trajectory_error_cm_per_frame.abs() < 1e-12);
        assert!(m.position_error_cm.is_some_and(|e| e.abs() < 1e-12));
        // Rounding of p - 3p + 3p - p, times 60³.
        assert!(m.jerk_cm_per_s3 < 1e-6, "{}", m.jerk_cm_per_s3);
        // Sliding 1 cm a frame with the feet 5 cm under the floor: the measures say so.
        let lowest = body
            .tpose()
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min);
        let sliding: Vec<Positions> = (0..30)
            .map(|t| {
                body.tpose()
                    .map(|p| p + Vector3::new(t as f64, -5.0 - lowest, 0.0))
            })
            .collect();
        let m = measure(&sliding, &context, Some(&still));
        assert!((m.foot_skating_cm_per_s - 60.0).abs() < 1e-9, "{m:?}");
        assert!((m.trajectory_error_cm_per_frame - 1.0).abs() < 1e-9);
        assert!(m.floor_penetration_cm > 4.0, "{m:?}");
        assert!(m.position_error_cm.unwrap() > 100.0);
        assert!(
            body_height(&body) > 120.0 && body_height(&body) < 160.0,
            "{}",
            body_height(&body)
        );
    }

    #[test]
    fn a_foot_that_leaves_the_floor_at_speed_at_once_shows_a_larger_lift_off_acceleration() {
        // The left toe touches for 20 frames, then moves along x: either speeding up by
        // 0.1 cm a frame each frame (360 cm/s²) or at 1 cm a frame from the first free frame
        // (a jump to 60 cm/s in one frame: 3,600 cm/s²). The other points stay in contact.
        let body = Body::reference();
        let toe = CONTACT_JOINTS[1];
        let contacts: Vec<[bool; 4]> = (0..40).map(|t| [true, t < 20, true, true]).collect();
        let velocity = vec![Vector3::zeros(); 40];
        let context = MeasureContext {
            body: &body,
            contacts: &contacts,
            root_velocity: &velocity,
            fps: 60.0,
        };
        let motion = |x: &dyn Fn(f64) -> f64| -> Vec<Positions> {
            (0..40)
                .map(|t| {
                    let mut pose = body.tpose();
                    pose[toe].x += x((t as f64 - 19.0).max(0.0));
                    pose
                })
                .collect()
        };
        let smooth = measure(&motion(&|s| 0.05 * s * (s + 1.0)), &context, None);
        let jump = measure(&motion(&|s| s), &context, None);
        let a = |m: Measures| m.lift_off_acceleration_cm_per_s2;
        assert!((a(smooth) - 360.0).abs() < 1e-6, "{}", a(smooth));
        assert!((a(jump) - 3600.0).abs() < 1e-6, "{}", a(jump));
        // A point whose contact ends without it moving does not accelerate.
        let standing = measure(&motion(&|_| 0.0), &context, None);
        assert!(a(standing).abs() < 1e-9, "{}", a(standing));
    }
}
