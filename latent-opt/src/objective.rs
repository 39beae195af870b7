//! The kinematic objective of the paper's Section 3.2 on features, with its exact gradient,
//! and a pose term the paper does not have (ARCHITECTURE.md, mocap-latent-opt).
//!
//! World positions are rebuilt from the (de-standardized) features as
//! `mocap_skeleton::positions_from_features` does: the reference point and facing start at
//! the origin, facing `φ_{t+1} = φ_t + ω_t`, point `r_{t+1} = r_t + R(φ_{t+1}) (vx_t, 0, vz_t)`,
//! joints `P_{t,j} = R(φ_t) l_{t,j} + r_t`. The gradient runs that recurrence backwards.

use mocap_skeleton::{
    CONTACT_JOINTS, FEATURE_COUNT, FeatureFrame, JOINT_COUNT, PARENTS, VELOCITY_X, VELOCITY_Z,
    YAW_VELOCITY,
};

/// Weights of the terms (the paper: 5, 5, 0.5, and no pose term).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectiveWeights {
    /// Bone-length term.
    pub bones: f64,
    /// Foot-contact term.
    pub contacts: f64,
    /// Trajectory term.
    pub trajectory: f64,
    /// Pose term (not in the paper: 0).
    pub pose: f64,
}

impl Default for ObjectiveWeights {
    fn default() -> Self {
        ObjectiveWeights {
            bones: 5.0,
            contacts: 5.0,
            trajectory: 0.5,
            pose: 0.0,
        }
    }
}

/// The terms of one evaluation, unweighted, and the weighted total.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Terms {
    /// Mean over frames and the 20 bones of (length - target length)², cm².
    pub bones: f64,
    /// Over frames and the 4 foot points, the mean of: the squared horizontal step to the
    /// next frame where the source has the foot in contact, plus the squared depth under the
    /// floor (y < 0) of any foot point; cm².
    pub contacts: f64,
    /// Mean over frames of the squared difference of (vx, vz, yaw velocity) from the
    /// reference's (the network's first answer).
    pub trajectory: f64,
    /// Mean over frames and the 21 joints of the squared distance (cm²) between each joint's
    /// place relative to the reference point and the reference pose's; 0 without one.
    pub pose: f64,
    /// The weighted sum of the four.
    pub total: f64,
}

/// What the optimized motion must satisfy.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicObjective {
    /// Target length of the bone ending at each canonical joint (index 0, the root, unused), cm.
    pub bone_lengths: [f64; JOINT_COUNT],
    /// Per frame, the source's contacts (left heel, left toe, right heel, right toe).
    pub contacts: Vec<[bool; 4]>,
    /// Per frame, the (vx, vz, yaw velocity) to follow.
    pub reference_velocities: Vec<[f64; 3]>,
    /// Per frame, the pose to stay near (features: the joints relative to the reference
    /// point), such as the IK baseline's answer; empty: no pose term.
    pub reference_pose: Vec<FeatureFrame>,
    /// Per frame, the (vx, vz, yaw velocity) of the path the result will be placed on, when
    /// that is not its own: the feet's world positions then travel it, so that the feet the
    /// term holds are held on the path they will walk. Empty: the features' own velocities
    /// (the paper).
    pub path: Vec<[f64; 3]>,
    /// Term weights.
    pub weights: ObjectiveWeights,
}

fn rotate(angle: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = angle.sin_cos();
    [c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]]
}

/// Rᵀ v.
fn rotate_back(angle: f64, v: [f64; 3]) -> [f64; 3] {
    rotate(-angle, v)
}

/// (dR/dφ) v.
fn rotate_derivative(angle: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = angle.sin_cos();
    [-s * v[0] + c * v[2], 0.0, -c * v[0] - s * v[2]]
}

fn local(frame: &FeatureFrame, joint: usize) -> [f64; 3] {
    let i = 3 * (joint + 1);
    [frame[i], frame[i + 1], frame[i + 2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Each frame's root velocities (vx, vz, yaw velocity).
pub(crate) fn root_velocities(
    frames: &[FeatureFrame],
) -> impl ExactSizeIterator<Item = [f64; 3]> + '_ {
    frames
        .iter()
        .map(|f| [f[VELOCITY_X], f[VELOCITY_Z], f[YAW_VELOCITY]])
}

/// Facing and reference point of every frame, integrated from the (vx, vz, yaw velocity)
/// of each.
fn integrate(velocities: impl ExactSizeIterator<Item = [f64; 3]>) -> (Vec<f64>, Vec<[f64; 3]>) {
    let mut facing = Vec::with_capacity(velocities.len());
    let mut points = Vec::with_capacity(velocities.len());
    let (mut phi, mut r) = (0.0, [0.0; 3]);
    for [vx, vz, omega] in velocities {
        facing.push(phi);
        points.push(r);
        phi += omega;
        let step = rotate(phi, [vx, 0.0, vz]);
        r = [r[0] + step[0], r[1], r[2] + step[2]];
    }
    (facing, points)
}

impl KinematicObjective {
    /// The terms on `features` (de-standardized, one frame per entry).
    pub fn evaluate(&self, features: &[FeatureFrame]) -> Terms {
        self.run(features, None)
    }

    /// The terms and the gradient of the total with respect to every feature value.
    pub fn evaluate_with_gradient(&self, features: &[FeatureFrame]) -> (Terms, Vec<FeatureFrame>) {
        let mut gradient = vec![[0.0; FEATURE_COUNT]; features.len()];
        let terms = self.run(features, Some(&mut gradient));
        (terms, gradient)
    }

    fn run(
        &self,
        features: &[FeatureFrame],
        mut gradient: Option<&mut Vec<FeatureFrame>>,
    ) -> Terms {
        let frames = features.len();
        assert_eq!(self.contacts.len(), frames, "one contact row per frame");
        assert_eq!(
            self.reference_velocities.len(),
            frames,
            "one reference velocity per frame"
        );
        assert!(
            self.reference_pose.is_empty() || self.reference_pose.len() == frames,
            "no reference pose, or one per frame"
        );
        assert!(
            self.path.is_empty() || self.path.len() == frames,
            "no path, or one velocity per frame"
        );
        if frames == 0 {
            return Terms::default();
        }
        let w = self.weights;
        let mut terms = Terms::default();

        // Bone lengths: rigid per frame, so local positions suffice.
        let bone_count = (frames * (JOINT_COUNT - 1)) as f64;
        for (t, f) in features.iter().enumerate() {
            for joint in 1..JOINT_COUNT {
                let parent = PARENTS[joint].expect("only the root has no parent");
                let (a, b) = (local(f, joint), local(f, parent));
                let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
                let length = dot(d, d).sqrt();
                let error = length - self.bone_lengths[joint];
                terms.bones += error * error / bone_count;
                if let Some(g) = gradient.as_deref_mut()
                    && length > 1e-12
                {
                    let scale = w.bones * 2.0 * error / (bone_count * length);
                    for axis in 0..3 {
                        g[t][3 * (joint + 1) + axis] += scale * d[axis];
                        g[t][3 * (parent + 1) + axis] -= scale * d[axis];
                    }
                }
            }
        }

        // Trajectory: the velocities against the reference's.
        for (t, f) in features.iter().enumerate() {
            for (k, &index) in [VELOCITY_X, VELOCITY_Z, YAW_VELOCITY].iter().enumerate() {
                let error = f[index] - self.reference_velocities[t][k];
                terms.trajectory += error * error / frames as f64;
                if let Some(g) = gradient.as_deref_mut() {
                    g[t][index] += w.trajectory * 2.0 * error / frames as f64;
                }
            }
        }

        // Pose: every joint relative to the reference point, against the reference pose's.
        let joint_count = (frames * JOINT_COUNT) as f64;
        for (t, (f, r)) in features.iter().zip(&self.reference_pose).enumerate() {
            for i in 3..3 * (JOINT_COUNT + 1) {
                let error = f[i] - r[i];
                terms.pose += error * error / joint_count;
                if let Some(g) = gradient.as_deref_mut() {
                    g[t][i] += w.pose * 2.0 * error / joint_count;
                }
            }
        }

        // Feet: world positions through the integrated trajectory (the given path's, if any:
        // then the velocities do not move the feet).
        let own_path = self.path.is_empty();
        let (facing, points) = if own_path {
            integrate(root_velocities(features))
        } else {
            integrate(self.path.iter().copied())
        };
        let world = |t: usize, joint: usize| {
            let p = rotate(facing[t], local(&features[t], joint));
            [p[0] + points[t][0], p[1], p[2] + points[t][2]]
        };
        let foot_count = (frames * CONTACT_JOINTS.len()) as f64;
        // Steps are averaged over the contacts the source has, so that a clip with few
        // contacts still plants them as firmly as a walk does.
        let contact_count = self.contacts[..frames - 1]
            .iter()
            .flatten()
            .filter(|&&c| c)
            .count()
            .max(1) as f64;
        // Gradient of the total with respect to each world foot position.
        let mut world_grad = vec![[[0.0; 3]; 4]; frames];
        for t in 0..frames {
            for (k, &joint) in CONTACT_JOINTS.iter().enumerate() {
                let p = world(t, joint);
                let depth = (-p[1]).max(0.0);
                terms.contacts += depth * depth / foot_count;
                world_grad[t][k][1] -= w.contacts * 2.0 * depth / foot_count;
                if t + 1 < frames && self.contacts[t][k] {
                    let q = world(t + 1, joint);
                    let (dx, dz) = (q[0] - p[0], q[2] - p[2]);
                    terms.contacts += (dx * dx + dz * dz) / contact_count;
                    let s = w.contacts * 2.0 / contact_count;
                    world_grad[t + 1][k][0] += s * dx;
                    world_grad[t + 1][k][2] += s * dz;
                    world_grad[t][k][0] -= s * dx;
                    world_grad[t][k][2] -= s * dz;
                }
            }
        }
        terms.total = w.bones * terms.bones
            + w.contacts * terms.contacts
            + w.trajectory * terms.trajectory
            + w.pose * terms.pose;

        if let Some(g) = gradient {
            // P = R(φ_t) l + r_t: to the local positions, the facing and the point.
            let mut facing_grad = vec![0.0; frames];
            let mut point_grad = vec![[0.0; 3]; frames];
            for t in 0..frames {
                for (k, &joint) in CONTACT_JOINTS.iter().enumerate() {
                    let gp = world_grad[t][k];
                    let gl = rotate_back(facing[t], gp);
                    for axis in 0..3 {
                        g[t][3 * (joint + 1) + axis] += gl[axis];
                    }
                    facing_grad[t] +=
                        dot(gp, rotate_derivative(facing[t], local(&features[t], joint)));
                    point_grad[t] = [point_grad[t][0] + gp[0], 0.0, point_grad[t][2] + gp[2]];
                }
            }
            // Back through r_t = r_{t-1} + R(φ_t) v_{t-1} and φ_t = φ_{t-1} + ω_{t-1}, where
            // those are the features' own.
            if own_path {
                for t in (1..frames).rev() {
                    let v = [
                        features[t - 1][VELOCITY_X],
                        0.0,
                        features[t - 1][VELOCITY_Z],
                    ];
                    let gr = point_grad[t];
                    let gv = rotate_back(facing[t], gr);
                    g[t - 1][VELOCITY_X] += gv[0];
                    g[t - 1][VELOCITY_Z] += gv[2];
                    facing_grad[t] += dot(gr, rotate_derivative(facing[t], v));
                    point_grad[t - 1] = [
                        point_grad[t - 1][0] + gr[0],
                        0.0,
                        point_grad[t - 1][2] + gr[2],
                    ];
                    facing_grad[t - 1] += facing_grad[t];
                    g[t - 1][YAW_VELOCITY] += facing_grad[t];
                }
            }
        }
        terms
    }
}
