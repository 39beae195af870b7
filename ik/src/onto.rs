//! A motion written on the user's own rig (`retarget --onto rig.bvh`): its hierarchy, joint
//! names, offsets, channel layout, units and rest pose, every bone its own length.

use std::fmt;
use std::str::FromStr;

use mocap_io::{Bvh, Channel};
use mocap_skeleton::nalgebra::{Rotation3, UnitQuaternion, Vector3};
use mocap_skeleton::{
    Body, CONTACT_JOINTS, JOINT_COUNT, MappedClip, Positions, Skeleton, SourcePoint, joint,
};

use crate::body::fitting_ik;
use crate::rig::{RigPoser, SegmentTurns, TURNED_JOINTS};

/// Why a rig cannot be written onto.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum OntoError {
    /// Its head stands where its feet are in the rest pose: no up axis can be read.
    NoUpAxis,
    /// A rest pose or up axis named as none is.
    UnknownName {
        /// What was being named (`rest pose`, `up axis`).
        what: &'static str,
        /// The name given.
        name: String,
    },
}

impl fmt::Display for OntoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OntoError::NoUpAxis => f.write_str(
                "its head stands where its feet are in the rest pose: no up axis (give it)",
            ),
            OntoError::UnknownName { what, name } => write!(f, "no {what} `{name}`"),
        }
    }
}

impl std::error::Error for OntoError {}

/// Which pose of the rig is its rest pose: what joints outside the map keep, and what the
/// mapped ones turn from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RestPose {
    /// The rig's first frame (zero rotations when it has no frame).
    FirstFrame,
    /// Every rotation zero: the pose of the offsets (a bind pose saved as the hierarchy).
    Zero,
}

/// The rig's up axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpAxis {
    /// From the rest pose: the axis nearest the direction from the feet to the head.
    Auto,
    /// Y up (BVH's usual convention, and this project's).
    Y,
    /// Z up (as Blender can export).
    Z,
}

/// A rig to write onto, read and placed.
#[derive(Debug)]
pub struct OntoRig {
    /// The rig's file, read onto the canonical body (cm).
    pub mapped: MappedClip,
    /// Its rest pose, local translations and rotations (cm).
    rest_translations: Vec<Vector3<f64>>,
    rest_rotations: Vec<UnitQuaternion<f64>>,
    /// Its canonical joints in the rest pose (cm, the rig's world).
    rest_points: Positions,
    /// Turns this project's Y-up world into the rig's.
    pub to_rig: Rotation3<f64>,
    /// The up axis found or given, for the report (`y`, `-z`).
    pub up: &'static str,
    /// The rest pose the rig turns from.
    pub rest: RestPose,
}

/// How a rig's pose came out: the motion at the source's rate and the fit at 60 fps.
#[derive(Debug)]
pub struct OntoResult {
    /// The BVH, in the rig's units and layout.
    pub bvh: Bvh,
    /// The rig's mapped points at 60 fps, in this project's Y-up world (cm).
    pub points: Vec<Positions>,
    /// How near they came to the answer.
    pub fit: OntoFit,
}

/// How near the rig's mapped points came to the canonical answer, at 60 fps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OntoFit {
    /// Mean distance (cm) of all mapped points.
    pub mean: f64,
    /// Worst distance (cm) of a mapped point.
    pub worst: f64,
    /// The worst distance of an ankle or toe (cm).
    pub feet_worst: f64,
    /// The worst distance of the hips (cm): how far they sank where the rig's pelvis left a
    /// straight leg short.
    pub hips_worst: f64,
    /// Frames whose ankles and toes did not all come within the IK's tolerance (1e-3 cm) of
    /// the answer's.
    pub frames_not_reached: usize,
}

impl OntoRig {
    /// The rig of `mapped` (a BVH read onto the canonical body), its rest pose and up axis as
    /// given.
    pub fn new(mapped: MappedClip, rest: RestPose, up: UpAxis) -> Result<OntoRig, OntoError> {
        let motion = &mapped.motion;
        let skeleton = motion.skeleton();
        let (rest_translations, rest_rotations) = match rest {
            RestPose::FirstFrame if motion.frame_count() > 0 => (
                motion.translations(0).to_vec(),
                motion.rotations(0).to_vec(),
            ),
            _ => (
                skeleton.offsets().to_vec(),
                vec![UnitQuaternion::identity(); skeleton.len()],
            ),
        };
        let (positions, rotations) =
            skeleton.forward_kinematics(&rest_translations, &rest_rotations);
        let rest_points = mapped.resolved.canonical_positions(&positions, &rotations);
        let (to_rig, up) = match up {
            UpAxis::Y => (Rotation3::identity(), "y"),
            UpAxis::Z => (z_up(), "z"),
            UpAxis::Auto => find_up(&rest_points)?,
        };
        Ok(OntoRig {
            mapped,
            rest_translations,
            rest_rotations,
            rest_points,
            to_rig,
            up,
            rest,
        })
    }

    /// The rig's canonical body, measured in its rest pose: every bone its own length.
    pub fn body(&self) -> Body {
        Body::measure(&self.rest_points)
    }

    /// The turns of the rig's head, hands and feet from their rest orientations that give
    /// them the source's, one per frame of the source (in the rig's world).
    ///
    /// Each is the source joint's world turn from its zero pose, after the turn that faces the
    /// rig's rest the way the source's zero pose faces: a rig in the source's zero pose would
    /// have the source's orientations. `RigPoser` takes the head's whole and the hands' and
    /// feet's twist about their bones.
    fn source_turns(&self, source: &MappedClip) -> Vec<SegmentTurns> {
        let motion = &source.motion;
        let skeleton = motion.skeleton();
        let zero = vec![UnitQuaternion::identity(); skeleton.len()];
        let source_rest = source
            .resolved
            .canonical_positions(&skeleton.rest_positions(), &zero);
        let rig_rest = self.rest_points.map(|p| self.to_rig.inverse() * p);
        // From the rig's rest facing to the source's zero pose's, about the up axis.
        // Ahead: left crossed with up.
        let facing = |p: &Positions| {
            let left = p[joint::LEFT_UP_LEG] - p[joint::RIGHT_UP_LEG];
            Vector3::new(-left.z, 0.0, left.x)
        };
        let face_source =
            UnitQuaternion::rotation_between(&facing(&rig_rest), &facing(&source_rest))
                .unwrap_or_else(|| {
                    // Facing the opposite way: a half turn about up.
                    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
                });
        let to_rig = UnitQuaternion::from_rotation_matrix(&self.to_rig);
        let carriers: Vec<(usize, usize)> = TURNED_JOINTS
            .iter()
            .filter(|&&c| matches!(source.resolved.points[c].source, SourcePoint::Joint(_)))
            .map(|&c| (c, source.resolved.points[c].joint))
            .collect();
        (0..motion.frame_count())
            .map(|f| {
                let (_, world) =
                    skeleton.forward_kinematics(motion.translations(f), motion.rotations(f));
                let mut turns: SegmentTurns = [None; JOINT_COUNT];
                for &(c, j) in &carriers {
                    turns[c] = Some(to_rig * world[j] * face_source * to_rig.inverse());
                }
                turns
            })
            .collect()
    }

    /// Poses the rig on `targets` (canonical positions at 60 fps, this project's world), its
    /// head, hands and feet turned as `source`'s (see [`OntoRig::source_turns`]), at the
    /// source's own rate and frame count.
    ///
    /// Each written frame is solved, the answer's positions interpolated to its time: turning
    /// 60 fps solutions into 120 fps by interpolating rotations slid planted feet (69 of 5,010
    /// contact steps over 0.5 cm, 1.6 cm at worst, on the mocapbank rig under LocomotionFlat09),
    /// where the interpolated targets of a planted foot stay on its place.
    pub fn pose(&self, targets: &[Positions], source: &MappedClip) -> OntoResult {
        let (fps, frames) = (source.motion.fps(), source.motion.frame_count());
        // Posed on the skeleton it is written with (position channels only added), so the
        // motion needs no copy.
        let skeleton = with_root_positions(self.mapped.motion.skeleton());
        let mut poser = RigPoser::new(
            &skeleton,
            &self.mapped.resolved,
            &self.rest_translations,
            &self.rest_rotations,
        )
        .with_up_axis(self.up_axis());
        let on_rig: Vec<Positions> = positions_at(targets, 60.0, fps, frames)
            .iter()
            .map(|frame| frame.map(|p| self.to_rig * p))
            .collect();
        let (written, _) = poser.pose_motion_turned(&on_rig, &self.source_turns(source), fps);
        // The fit and the feet are measured at the answer's 60 fps, on the written motion.
        let motion = written.resample_frames(60.0, targets.len());
        let on_rig: Vec<Positions> = targets
            .iter()
            .map(|frame| frame.map(|p| self.to_rig * p))
            .collect();
        let from_rig = self.to_rig.inverse();
        let mut points = Vec::with_capacity(targets.len());
        let (mut sum, mut worst, mut feet_worst, mut hips_worst) = (0.0, 0.0_f64, 0.0_f64, 0.0_f64);
        // Counted from the feet themselves: the solver's report also counts the knees and the
        // hips' height, which it is not meant to reach.
        let mut frames_not_reached = 0;
        for (f, target) in on_rig.iter().enumerate() {
            let mut frame_feet = 0.0_f64;
            let reached = poser.mapped_points(motion.translations(f), motion.rotations(f));
            for (j, (a, b)) in reached.iter().zip(target).enumerate() {
                let distance = (a - b).norm();
                sum += distance;
                worst = worst.max(distance);
                if CONTACT_JOINTS.contains(&j) {
                    frame_feet = frame_feet.max(distance);
                } else if j == joint::HIPS {
                    hips_worst = hips_worst.max(distance);
                }
            }
            feet_worst = feet_worst.max(frame_feet);
            frames_not_reached += usize::from(frame_feet > fitting_ik().tolerance);
            points.push(reached.map(|p| from_rig * p));
        }
        OntoResult {
            bvh: written.to_bvh(self.mapped.unit),
            points,
            fit: OntoFit {
                mean: sum / (targets.len() * JOINT_COUNT).max(1) as f64,
                worst,
                feet_worst,
                hips_worst,
                frames_not_reached,
            },
        }
    }

    /// The rig's up axis as an index (0 x, 1 y, 2 z).
    fn up_axis(&self) -> usize {
        let up = self.to_rig * Vector3::y();
        (0..3)
            .max_by(|&a, &b| up[a].abs().total_cmp(&up[b].abs()))
            .expect("three axes")
    }
}

impl RestPose {
    /// Both, as a command line lists them.
    pub const ALL: [RestPose; 2] = [RestPose::FirstFrame, RestPose::Zero];

    /// The name a command line gives it.
    pub fn name(self) -> &'static str {
        match self {
            RestPose::FirstFrame => "first-frame",
            RestPose::Zero => "zero",
        }
    }
}

impl FromStr for RestPose {
    type Err = OntoError;

    fn from_str(name: &str) -> Result<RestPose, OntoError> {
        named(&RestPose::ALL, RestPose::name, "rest pose", name)
    }
}

impl UpAxis {
    /// Every choice, as a command line lists them.
    pub const ALL: [UpAxis; 3] = [UpAxis::Auto, UpAxis::Y, UpAxis::Z];

    /// The name a command line gives it.
    pub fn name(self) -> &'static str {
        match self {
            UpAxis::Auto => "auto",
            UpAxis::Y => "y",
            UpAxis::Z => "z",
        }
    }
}

impl FromStr for UpAxis {
    type Err = OntoError;

    fn from_str(name: &str) -> Result<UpAxis, OntoError> {
        named(&UpAxis::ALL, UpAxis::name, "up axis", name)
    }
}

/// The one of `all` whose `name_of` is `name`, or an error saying no `what` is so named.
fn named<T: Copy>(
    all: &[T],
    name_of: fn(T) -> &'static str,
    what: &'static str,
    name: &str,
) -> Result<T, OntoError> {
    all.iter()
        .copied()
        .find(|&choice| name_of(choice) == name)
        .ok_or_else(|| OntoError::UnknownName {
            what,
            name: name.to_string(),
        })
}

/// Y up to Z up: a quarter turn about X (our +Y becomes +Z, our forward +Z becomes -Y).
fn z_up() -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
}

/// The world axis nearest the direction from the feet to the head in the rest pose, and the
/// turn from this project's Y up to it.
fn find_up(points: &Positions) -> Result<(Rotation3<f64>, &'static str), OntoError> {
    let feet = 0.5 * (points[joint::LEFT_FOOT] + points[joint::RIGHT_FOOT]);
    let up = points[joint::HEAD] - feet;
    if up.norm() < 1e-6 {
        return Err(OntoError::NoUpAxis);
    }
    let axis = (0..3)
        .max_by(|&a, &b| up[a].abs().total_cmp(&up[b].abs()))
        .expect("three axes");
    let quarter = std::f64::consts::FRAC_PI_2;
    let found = match (axis, up[axis] > 0.0) {
        (1, true) => (Rotation3::identity(), "y"),
        (2, true) => (z_up(), "z"),
        (2, false) => (
            Rotation3::from_axis_angle(&Vector3::x_axis(), -quarter),
            "-z",
        ),
        (0, true) => (
            Rotation3::from_axis_angle(&Vector3::z_axis(), -quarter),
            "x",
        ),
        (0, false) => (
            Rotation3::from_axis_angle(&Vector3::z_axis(), quarter),
            "-x",
        ),
        _ => (
            Rotation3::from_axis_angle(&Vector3::z_axis(), 2.0 * quarter),
            "-y",
        ),
    };
    Ok(found)
}

/// `count` frames at `fps` of positions given at `from_fps`, each interpolated between the two
/// nearest (frame k at time k / fps; times past the last frame hold it, as
/// `Motion::resample_frames` does).
fn positions_at(positions: &[Positions], from_fps: f64, fps: f64, count: usize) -> Vec<Positions> {
    let Some(last) = positions.len().checked_sub(1) else {
        return Vec::new();
    };
    (0..count)
        .map(|k| {
            let at = (k as f64 * from_fps / fps).min(last as f64);
            let before = (at.floor() as usize).min(last);
            let after = (before + 1).min(last);
            let t = at - before as f64;
            std::array::from_fn(|j| positions[before][j].lerp(&positions[after][j], t))
        })
        .collect()
}

/// The rig's skeleton, its root given position channels if it had none (the motion travels).
fn with_root_positions(skeleton: &Skeleton) -> Skeleton {
    let mut channels = skeleton.channels().to_vec();
    if !channels[0].iter().any(|c| !c.is_rotation()) {
        let mut root = vec![Channel::Xposition, Channel::Yposition, Channel::Zposition];
        root.extend_from_slice(&channels[0]);
        channels[0] = root;
    }
    Skeleton::new(
        skeleton.names().to_vec(),
        skeleton.parents().to_vec(),
        skeleton.offsets().to_vec(),
        skeleton.end_sites().to_vec(),
        channels,
    )
}
