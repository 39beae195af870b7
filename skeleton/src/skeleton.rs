//! A joint hierarchy with rest offsets and channel layout, and forward kinematics on it.

use mocap_io::{Bvh, Channel, Joint};
use nalgebra::{UnitQuaternion, Vector3};

use crate::SkeletonError;

/// A joint hierarchy: names, parents (in depth-first order, as in BVH), rest offsets,
/// End Sites and the BVH channel layout each joint is read from and written to.
///
/// Lengths are in the skeleton's units: centimetres once a joint map's unit has been applied
/// by [`crate::Motion::from_bvh`], file units when read with unit 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    offsets: Vec<Vector3<f64>>,
    end_sites: Vec<Option<Vector3<f64>>>,
    channels: Vec<Vec<Channel>>,
}

impl Skeleton {
    /// A skeleton from its parts, joints in depth-first order (as a BVH file lists them), the
    /// root first.
    ///
    /// # Panics
    /// When the lengths differ or the joints are not in depth-first order: skeletons built in
    /// code are the programmer's to get right (files go through [`Skeleton::from_bvh`]).
    #[track_caller]
    pub fn new(
        names: Vec<String>,
        parents: Vec<Option<usize>>,
        offsets: Vec<Vector3<f64>>,
        end_sites: Vec<Option<Vector3<f64>>>,
        channels: Vec<Vec<Channel>>,
    ) -> Skeleton {
        let n = names.len();
        assert!(n > 0, "a skeleton needs a root");
        assert!(
            parents.len() == n && offsets.len() == n && end_sites.len() == n && channels.len() == n,
            "skeleton parts of different lengths"
        );
        assert!(parents[0].is_none(), "joint 0 must be the root");
        // Depth-first order, as BVH lists joints: each parent is on the path from the root to
        // the joint listed just before.
        let mut path: Vec<usize> = vec![0];
        for (i, parent) in parents.iter().enumerate().skip(1) {
            let parent = parent.expect("only joint 0 is a root");
            while path.last().is_some_and(|&top| top != parent) {
                path.pop();
            }
            assert!(!path.is_empty(), "joint {i} is not in depth-first order");
            path.push(i);
        }
        Skeleton {
            names,
            parents,
            offsets,
            end_sites,
            channels,
        }
    }

    /// The hierarchy of a BVH file, lengths multiplied by `unit` (centimetres per file unit).
    ///
    /// Fails when a joint lists a rotation axis twice, which no single Euler order can hold.
    pub fn from_bvh(bvh: &Bvh, unit: f64) -> Result<Skeleton, SkeletonError> {
        for joint in bvh.joints() {
            rotation_axes_checked(joint)?;
        }
        let joints = bvh.joints();
        Ok(Skeleton {
            names: joints.iter().map(|j| j.name.clone()).collect(),
            parents: joints.iter().map(|j| j.parent).collect(),
            offsets: joints
                .iter()
                .map(|j| Vector3::from(j.offset) * unit)
                .collect(),
            end_sites: joints
                .iter()
                .map(|j| j.end_site.map(|e| Vector3::from(e) * unit))
                .collect(),
            channels: joints.iter().map(|j| j.channels.clone()).collect(),
        })
    }

    /// The same hierarchy with the channel layout this project writes: six channels on the root
    /// (`Xposition Yposition Zposition Zrotation Yrotation Xrotation`), three rotations on every
    /// other joint. Every BVH reader then shows the same body (SPEC.md).
    pub fn with_standard_layout(&self) -> Skeleton {
        let rotations = [Channel::Zrotation, Channel::Yrotation, Channel::Xrotation];
        let channels = (0..self.len())
            .map(|j| {
                if j == 0 {
                    [Channel::Xposition, Channel::Yposition, Channel::Zposition]
                        .into_iter()
                        .chain(rotations)
                        .collect()
                } else {
                    rotations.to_vec()
                }
            })
            .collect();
        Skeleton {
            channels,
            ..self.clone()
        }
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Always false: a skeleton has a root.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Joint names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Parent of each joint (`None` for the root).
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }

    /// Rest offset of each joint from its parent.
    pub fn offsets(&self) -> &[Vector3<f64>] {
        &self.offsets
    }

    /// Mutable rest offsets (bone vectors), for scaling a body.
    pub fn offsets_mut(&mut self) -> &mut [Vector3<f64>] {
        &mut self.offsets
    }

    /// End Site offset of each joint, if it has one.
    pub fn end_sites(&self) -> &[Option<Vector3<f64>>] {
        &self.end_sites
    }

    /// The BVH channels of each joint.
    pub fn channels(&self) -> &[Vec<Channel>] {
        &self.channels
    }

    /// The index of the joint with this exact name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Children of `joint`, in order.
    pub fn children(&self, joint: usize) -> impl Iterator<Item = usize> + '_ {
        (joint + 1..self.len()).filter(move |&c| self.parents[c] == Some(joint))
    }

    /// Joints from `joint` up to the root, `joint` first.
    pub fn ancestors(&self, joint: usize) -> impl Iterator<Item = usize> + '_ {
        std::iter::successors(Some(joint), move |&j| self.parents[j])
    }

    /// World positions and rotations of every joint for one pose.
    ///
    /// `translations[j]` and `rotations[j]` are joint j's local translation (its offset, or its
    /// position channels) and local rotation. Results go into `positions` and `world`, which
    /// must have one slot per joint; nothing is allocated, so this is the inner loop of IK.
    ///
    /// # Panics
    /// When a slice does not have one entry per joint.
    #[track_caller]
    pub fn forward_kinematics_into(
        &self,
        translations: &[Vector3<f64>],
        rotations: &[UnitQuaternion<f64>],
        positions: &mut [Vector3<f64>],
        world: &mut [UnitQuaternion<f64>],
    ) {
        let n = self.len();
        assert!(
            translations.len() == n
                && rotations.len() == n
                && positions.len() == n
                && world.len() == n,
            "forward kinematics needs one translation, rotation and output slot per joint"
        );
        positions[0] = translations[0];
        world[0] = rotations[0];
        for j in 1..n {
            // Parents come first, so their world transform is already known.
            let p = self.parents[j].expect("only joint 0 is a root");
            positions[j] = positions[p] + world[p] * translations[j];
            world[j] = world[p] * rotations[j];
        }
    }

    /// Forward kinematics of one pose, allocating its results: (positions, rotations).
    pub fn forward_kinematics(
        &self,
        translations: &[Vector3<f64>],
        rotations: &[UnitQuaternion<f64>],
    ) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
        let mut positions = vec![Vector3::zeros(); self.len()];
        let mut world = vec![UnitQuaternion::identity(); self.len()];
        self.forward_kinematics_into(translations, rotations, &mut positions, &mut world);
        (positions, world)
    }

    /// World positions of the rest pose (every rotation zero, root at the origin plus its
    /// offset).
    pub fn rest_positions(&self) -> Vec<Vector3<f64>> {
        let rotations = vec![UnitQuaternion::identity(); self.len()];
        self.forward_kinematics(&self.offsets, &rotations).0
    }

    /// The skeleton as a BVH hierarchy (lengths divided by `unit`), for writing.
    pub(crate) fn bvh_joints(&self, unit: f64) -> Vec<Joint> {
        (0..self.len())
            .map(|j| Joint {
                name: self.names[j].clone(),
                parent: self.parents[j],
                offset: (self.offsets[j] / unit).into(),
                channels: self.channels[j].clone(),
                end_site: self.end_sites[j].map(|e| (e / unit).into()),
            })
            .collect()
    }
}

/// The rotation axes of a joint's channels, in order; an error if an axis repeats.
pub(crate) fn rotation_axes_checked(joint: &Joint) -> Result<Vec<usize>, SkeletonError> {
    let axes: Vec<usize> = joint
        .channels
        .iter()
        .filter(|c| c.is_rotation())
        .map(|c| c.axis())
        .collect();
    let mut seen = [false; 3];
    for &a in &axes {
        if std::mem::replace(&mut seen[a], true) {
            return Err(SkeletonError::Layout {
                joint: joint.name.clone(),
                what: "a rotation axis is listed twice; only Tait-Bryan orders are supported"
                    .to_string(),
            });
        }
    }
    Ok(axes)
}
