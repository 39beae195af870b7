//! The canonical 21-joint body, its bone groups and ratios, and T-poses.

use mocap_io::Channel;
use nalgebra::Vector3;

use crate::motion::Motion;
use crate::skeleton::Skeleton;

/// Number of canonical joints.
pub const JOINT_COUNT: usize = 21;

/// Canonical joint positions of one frame (cm).
pub type Positions = [Vector3<f64>; JOINT_COUNT];

/// Canonical joint names, in index order (Holden's 21-joint subset of the CMU skeleton).
pub const JOINT_NAMES: [&str; JOINT_COUNT] = [
    "Hips",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "LeftToe",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "RightToe",
    "Spine",
    "Spine1",
    "Neck",
    "Head",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "LeftHandEnd",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "RightHandEnd",
];

/// Parent of each canonical joint (`None` for Hips).
pub const PARENTS: [Option<usize>; JOINT_COUNT] = [
    None,
    Some(0),
    Some(1),
    Some(2),
    Some(3),
    Some(0),
    Some(5),
    Some(6),
    Some(7),
    Some(0),
    Some(9),
    Some(10),
    Some(11),
    Some(10),
    Some(13),
    Some(14),
    Some(15),
    Some(10),
    Some(17),
    Some(18),
    Some(19),
];

/// Named indices of the canonical joints.
#[allow(missing_docs)]
pub mod joint {
    pub const HIPS: usize = 0;
    pub const LEFT_UP_LEG: usize = 1;
    pub const LEFT_LEG: usize = 2;
    pub const LEFT_FOOT: usize = 3;
    pub const LEFT_TOE: usize = 4;
    pub const RIGHT_UP_LEG: usize = 5;
    pub const RIGHT_LEG: usize = 6;
    pub const RIGHT_FOOT: usize = 7;
    pub const RIGHT_TOE: usize = 8;
    pub const SPINE: usize = 9;
    pub const SPINE1: usize = 10;
    pub const NECK: usize = 11;
    pub const HEAD: usize = 12;
    pub const LEFT_ARM: usize = 13;
    pub const LEFT_FORE_ARM: usize = 14;
    pub const LEFT_HAND: usize = 15;
    pub const LEFT_HAND_END: usize = 16;
    pub const RIGHT_ARM: usize = 17;
    pub const RIGHT_FORE_ARM: usize = 18;
    pub const RIGHT_HAND: usize = 19;
    pub const RIGHT_HAND_END: usize = 20;

    /// Each leg's chain, hip to toe: `LEGS[0]` left, `LEGS[1]` right.
    pub const LEGS: [[usize; 4]; 2] = [
        [LEFT_UP_LEG, LEFT_LEG, LEFT_FOOT, LEFT_TOE],
        [RIGHT_UP_LEG, RIGHT_LEG, RIGHT_FOOT, RIGHT_TOE],
    ];

    /// Each arm's chain, shoulder to hand end: `ARMS[0]` left, `ARMS[1]` right.
    pub const ARMS: [[usize; 4]; 2] = [
        [LEFT_ARM, LEFT_FORE_ARM, LEFT_HAND, LEFT_HAND_END],
        [RIGHT_ARM, RIGHT_FORE_ARM, RIGHT_HAND, RIGHT_HAND_END],
    ];
}

/// The index of a canonical joint name.
pub fn canonical_index(name: &str) -> Option<usize> {
    JOINT_NAMES.iter().position(|&n| n == name)
}

/// The five bone groups whose lengths the ratios scale, in the order of the ratio vector Z.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BoneGroup {
    /// Right arm, forearm and hand bones.
    RightArm = 0,
    /// Left arm, forearm and hand bones.
    LeftArm = 1,
    /// Right thigh, shin and foot bones.
    RightLeg = 2,
    /// Left thigh, shin and foot bones.
    LeftLeg = 3,
    /// Hips-Spine, Spine-Spine1, Spine1-Neck, Neck-Head, and the Spine1-Arm and Hips-UpLeg
    /// links.
    Spine = 4,
}

impl BoneGroup {
    /// The groups in ratio order.
    pub const ALL: [BoneGroup; 5] = [
        BoneGroup::RightArm,
        BoneGroup::LeftArm,
        BoneGroup::RightLeg,
        BoneGroup::LeftLeg,
        BoneGroup::Spine,
    ];

    /// The group of the bone that ends at canonical joint `child` (1..21).
    pub fn of_bone(child: usize) -> BoneGroup {
        use joint::*;
        match child {
            LEFT_LEG | LEFT_FOOT | LEFT_TOE => BoneGroup::LeftLeg,
            RIGHT_LEG | RIGHT_FOOT | RIGHT_TOE => BoneGroup::RightLeg,
            LEFT_FORE_ARM | LEFT_HAND | LEFT_HAND_END => BoneGroup::LeftArm,
            RIGHT_FORE_ARM | RIGHT_HAND | RIGHT_HAND_END => BoneGroup::RightArm,
            _ => BoneGroup::Spine,
        }
    }

    /// A short lower-case name (`right-arm`, ...).
    pub fn name(self) -> &'static str {
        match self {
            BoneGroup::RightArm => "right-arm",
            BoneGroup::LeftArm => "left-arm",
            BoneGroup::RightLeg => "right-leg",
            BoneGroup::LeftLeg => "left-leg",
            BoneGroup::Spine => "spine",
        }
    }
}

/// Bone-length ratios in group order: right arm, left arm, right leg, left leg, spine.
pub type Ratios = [f64; 5];

/// Symmetric ratios (arms, legs, spine) as the five of [`Ratios`].
pub fn symmetric_ratios(arms: f64, legs: f64, spine: f64) -> Ratios {
    [arms, arms, legs, legs, spine]
}

/// Direction of each canonical bone in a T-pose: the character faces +Z with Y up, so its
/// left is +X. Chains point along fixed axes: legs down, feet forward, spine and head up, arms
/// out. The bones that leave a joint with several children (Hips to UpLeg and to Spine, Spine1
/// to Neck and to Arm) keep their directions in the CMU rest pose of the reference body: one
/// rotation of Hips or Spine1 cannot change the angles between siblings, so only these
/// directions let IK reach a CMU pose exactly.
fn tpose_direction(child: usize) -> Vector3<f64> {
    use joint::*;
    let side = if matches!(child, 1..=4 | 13..=16) {
        1.0
    } else {
        -1.0
    };
    let v = match child {
        // CMU rest offsets of LeftUpLeg, RightUpLeg, LowerBack + Spine, Neck + Neck1,
        // LeftArm, RightArm (rest.bvh, any unit).
        LEFT_UP_LEG => Vector3::new(1.363060, -1.794630, 0.839290),
        RIGHT_UP_LEG => Vector3::new(-1.305520, -1.794630, 0.839290),
        SPINE => Vector3::new(0.028270, 2.035590, -0.193380),
        NECK => Vector3::new(-0.054170, 1.746240, 0.172020),
        LEFT_ARM => Vector3::new(3.362410, 1.200890, -0.311210),
        RIGHT_ARM => Vector3::new(-3.136600, 1.374050, -0.404650),
        LEFT_LEG | LEFT_FOOT | RIGHT_LEG | RIGHT_FOOT => Vector3::new(0.0, -1.0, 0.0),
        LEFT_TOE | RIGHT_TOE => Vector3::new(0.0, 0.0, 1.0),
        SPINE1 | HEAD => Vector3::new(0.0, 1.0, 0.0),
        _ => Vector3::new(side, 0.0, 0.0),
    };
    v.normalize()
}

/// Joints of [`Body::skeleton`]: the 21 canonical joints and four zero-length helpers.
pub const SKELETON_JOINT_COUNT: usize = 25;

/// The index in [`Body::skeleton`] of each canonical joint.
pub const SKELETON_INDEX: [usize; JOINT_COUNT] = [
    0, 2, 3, 4, 5, 7, 8, 9, 10, 11, 12, 13, 14, 16, 17, 18, 19, 21, 22, 23, 24,
];

/// [`Body::skeleton`] in depth-first order: name, parent, canonical joint (None: a helper).
const SKELETON_LAYOUT: [(&str, Option<usize>, Option<usize>); SKELETON_JOINT_COUNT] = [
    ("Hips", None, Some(0)),
    ("LHipJoint", Some(0), None),
    ("LeftUpLeg", Some(1), Some(1)),
    ("LeftLeg", Some(2), Some(2)),
    ("LeftFoot", Some(3), Some(3)),
    ("LeftToe", Some(4), Some(4)),
    ("RHipJoint", Some(0), None),
    ("RightUpLeg", Some(6), Some(5)),
    ("RightLeg", Some(7), Some(6)),
    ("RightFoot", Some(8), Some(7)),
    ("RightToe", Some(9), Some(8)),
    ("Spine", Some(0), Some(9)),
    ("Spine1", Some(11), Some(10)),
    ("Neck", Some(12), Some(11)),
    ("Head", Some(13), Some(12)),
    ("LeftShoulder", Some(12), None),
    ("LeftArm", Some(15), Some(13)),
    ("LeftForeArm", Some(16), Some(14)),
    ("LeftHand", Some(17), Some(15)),
    ("LeftHandEnd", Some(18), Some(16)),
    ("RightShoulder", Some(12), None),
    ("RightArm", Some(20), Some(17)),
    ("RightForeArm", Some(21), Some(18)),
    ("RightHand", Some(22), Some(19)),
    ("RightHandEnd", Some(23), Some(20)),
];

/// A body of the canonical shape: the length of each of the 20 bones, indexed by the bone's
/// child joint (entry 0, the root, is unused and zero). Lengths in centimetres.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    lengths: [f64; JOINT_COUNT],
}

/// Bone lengths of the reference body (cm): the CMU rest pose of
/// `cmu31/pfnn_holden/rest.bvh` through the `cmu` map, times 5.6444 cm per unit. Its hips
/// stand 94.47 cm above the floor in the T-pose. A test recomputes these from the file.
const REFERENCE_LENGTHS: [f64; JOINT_COUNT] = [
    0.0,                // Hips
    13.573622682970747, // LeftUpLeg
    40.40147311506055,  // LeftLeg
    42.28431585105826,  // LeftFoot
    13.365044294518043, // LeftToe
    13.392208246739886, // RightUpLeg
    41.95971473002934,  // RightLeg
    42.38427324906992,  // RightFoot
    13.612780526372324, // RightToe
    11.542517384897995, // Spine
    11.57147573282214,  // Spine1
    9.908903606637562,  // Neck
    9.983710586850577,  // Head
    20.22931971692112,  // LeftArm
    28.1260452,         // LeftForeArm
    19.662606064000002, // LeftHand
    4.0372135439999965, // LeftHandEnd
    19.462963888821793, // RightArm
    29.587380359999997, // RightForeArm
    19.440273148000003, // RightHand
    3.5138083319999964, // RightHandEnd
];

impl Body {
    /// A body from bone lengths (cm) indexed by child joint; entry 0 is ignored.
    pub fn from_lengths(mut lengths: [f64; JOINT_COUNT]) -> Body {
        lengths[0] = 0.0;
        Body { lengths }
    }

    /// The built-in reference body every clip is normalized to (see ARCHITECTURE.md).
    pub fn reference() -> Body {
        Body::from_lengths(REFERENCE_LENGTHS)
    }

    /// Bone lengths (cm), indexed by child joint.
    pub fn lengths(&self) -> &[f64; JOINT_COUNT] {
        &self.lengths
    }

    /// The length of the bone ending at canonical joint `child`.
    pub fn length(&self, child: usize) -> f64 {
        self.lengths[child]
    }

    /// Lengths measured from canonical joint positions (one pose).
    pub fn measure(positions: &[Vector3<f64>; JOINT_COUNT]) -> Body {
        let mut lengths = [0.0; JOINT_COUNT];
        for (child, parent) in PARENTS.iter().enumerate() {
            if let Some(p) = parent {
                lengths[child] = (positions[child] - positions[*p]).norm();
            }
        }
        Body { lengths }
    }

    /// Lengths measured over many poses: the median of each bone (robust to the frames where a
    /// rig's helper joints stretch a mapped bone).
    pub fn measure_median(frames: &[[Vector3<f64>; JOINT_COUNT]]) -> Body {
        let mut lengths = [0.0; JOINT_COUNT];
        if frames.is_empty() {
            return Body { lengths };
        }
        let mut values = Vec::with_capacity(frames.len());
        for (child, parent) in PARENTS.iter().enumerate() {
            let Some(p) = parent else { continue };
            values.clear();
            values.extend(frames.iter().map(|f| (f[child] - f[*p]).norm()));
            values.sort_by(f64::total_cmp);
            lengths[child] = values[values.len() / 2];
        }
        Body { lengths }
    }

    /// This body with each bone multiplied by its group's ratio.
    pub fn scaled(&self, ratios: &Ratios) -> Body {
        let mut lengths = self.lengths;
        for (child, length) in lengths.iter_mut().enumerate().skip(1) {
            *length *= ratios[BoneGroup::of_bone(child) as usize];
        }
        Body { lengths }
    }

    /// Per group, the total length of this body's bones over the reference's: the ratios that
    /// scale `reference` to (the group lengths of) this body.
    pub fn ratios_to(&self, reference: &Body) -> Ratios {
        let mut mine = [0.0; 5];
        let mut theirs = [0.0; 5];
        for child in 1..JOINT_COUNT {
            let g = BoneGroup::of_bone(child) as usize;
            mine[g] += self.lengths[child];
            theirs[g] += reference.lengths[child];
        }
        std::array::from_fn(|g| mine[g] / theirs[g])
    }

    /// Height of the hips above the floor in the T-pose (the lowest heel or toe on the floor).
    pub fn hip_height(&self) -> f64 {
        let offsets = self.tpose_offsets();
        let mut relative = [Vector3::zeros(); JOINT_COUNT];
        for j in 1..JOINT_COUNT {
            relative[j] = relative[PARENTS[j].expect("only Hips is a root")] + offsets[j];
        }
        -CONTACT_JOINTS
            .iter()
            .map(|&j| relative[j].y)
            .fold(f64::INFINITY, f64::min)
    }

    /// Bone vectors of the T-pose, indexed by child joint (zero for the root).
    pub fn tpose_offsets(&self) -> [Vector3<f64>; JOINT_COUNT] {
        std::array::from_fn(|j| {
            if j == 0 {
                Vector3::zeros()
            } else {
                tpose_direction(j) * self.lengths[j]
            }
        })
    }

    /// World positions of the T-pose: facing +Z, hips above the origin at [`Body::hip_height`].
    pub fn tpose(&self) -> [Vector3<f64>; JOINT_COUNT] {
        let offsets = self.tpose_offsets();
        let mut positions = [Vector3::zeros(); JOINT_COUNT];
        positions[0] = Vector3::new(0.0, self.hip_height(), 0.0);
        for j in 1..JOINT_COUNT {
            let p = PARENTS[j].expect("only Hips is a root");
            positions[j] = positions[p] + offsets[j];
        }
        positions
    }

    /// The body as a skeleton in the T-pose (zero rotations give the T-pose), with the
    /// standard channel layout, so that IK can pose it and the result can be written.
    ///
    /// Besides the 21 canonical joints it has four helper joints of zero length, as the CMU
    /// rig has: `LHipJoint` and `RHipJoint` under Hips, `LeftShoulder` and `RightShoulder`
    /// under Spine1. Their rotations turn the hip and shoulder links on their own, as a pelvis
    /// and clavicles do; without them one rotation of Hips (or Spine1) would fix the angles
    /// between its three bones, and IK could not reach a real pose's 21 joints (CMU clips kept
    /// 3 cm of residual). [`SKELETON_INDEX`] gives each canonical joint's index in it.
    pub fn skeleton(&self) -> Skeleton {
        let offsets = self.tpose_offsets();
        let mut names = Vec::with_capacity(SKELETON_JOINT_COUNT);
        let mut parents = Vec::with_capacity(SKELETON_JOINT_COUNT);
        let mut skeleton_offsets = Vec::with_capacity(SKELETON_JOINT_COUNT);
        for (index, &(name, parent, canonical)) in SKELETON_LAYOUT.iter().enumerate() {
            debug_assert!(canonical.is_none_or(|c| SKELETON_INDEX[c] == index));
            names.push(name.to_string());
            parents.push(parent);
            skeleton_offsets.push(match canonical {
                Some(0) => Vector3::new(0.0, self.hip_height(), 0.0),
                Some(c) => offsets[c],
                None => Vector3::zeros(),
            });
        }
        Skeleton::new(
            names,
            parents,
            skeleton_offsets,
            vec![None; SKELETON_JOINT_COUNT],
            vec![Vec::<Channel>::new(); SKELETON_JOINT_COUNT],
        )
        .with_standard_layout()
    }
}

/// Canonical joint positions of every frame of a motion of a [`Body::skeleton`].
pub fn body_positions(motion: &Motion) -> Vec<Positions> {
    motion
        .world_positions()
        .iter()
        .map(|p| std::array::from_fn(|j| p[SKELETON_INDEX[j]]))
        .collect()
}

/// The mirror image of canonical positions: left and right exchanged (each left joint takes
/// its right twin's place and the reverse) and x negated, the character's left-right axis
/// in this project's world. A mirrored walk is a walk; mirroring twice gives the positions
/// back exactly. Mirror augmentation doubles a dataset's motion.
pub fn mirror_positions(positions: &[Positions]) -> Vec<Positions> {
    use joint::{ARMS, LEGS};
    let mut twin: [usize; JOINT_COUNT] = std::array::from_fn(|j| j);
    for (left, right) in LEGS[0]
        .iter()
        .zip(&LEGS[1])
        .chain(ARMS[0].iter().zip(&ARMS[1]))
    {
        twin[*left] = *right;
        twin[*right] = *left;
    }
    positions
        .iter()
        .map(|frame| {
            std::array::from_fn(|j| {
                let p = frame[twin[j]];
                Vector3::new(-p.x, p.y, p.z)
            })
        })
        .collect()
}

/// The four contact points, in the order of a frame's flags: left heel (LeftFoot), left toe,
/// right heel (RightFoot), right toe.
pub const CONTACT_JOINTS: [usize; 4] = [
    joint::LEFT_FOOT,
    joint::LEFT_TOE,
    joint::RIGHT_FOOT,
    joint::RIGHT_TOE,
];
