//! A BVH clip read onto the canonical body, the first step of every stage.

use std::path::Path;

use mocap_io::Bvh;

use crate::{JointMap, Motion, Positions, ResolvedMap, Skeleton, SkeletonError};

/// A clip with its joint map: the motion in centimetres at the file's frame rate, the map
/// (given or guessed) and the unit it gave, and the map placed on the rig.
#[derive(Clone, Debug)]
pub struct MappedClip {
    /// The joint map used.
    pub map: JointMap,
    /// Centimetres per file unit.
    pub unit: f64,
    /// The motion, in cm.
    pub motion: Motion,
    /// The map placed on the motion's skeleton.
    pub resolved: ResolvedMap,
}

impl MappedClip {
    /// Places a BVH on the canonical body with `map`, or with [`JointMap::guess`] when `None`.
    pub fn new(bvh: &Bvh, map: Option<JointMap>) -> Result<MappedClip, SkeletonError> {
        let file_skeleton = Skeleton::from_bvh(bvh, 1.0)?;
        let map = match map {
            Some(map) => map,
            None => JointMap::guess(&file_skeleton)?,
        };
        let unit = map.unit_for(&file_skeleton);
        let motion = Motion::from_bvh(bvh, unit)?;
        let resolved = map.resolve(motion.skeleton())?;
        Ok(MappedClip {
            map,
            unit,
            motion,
            resolved,
        })
    }

    /// Reads a BVH file and places it (see [`MappedClip::new`]).
    pub fn read(
        path: impl AsRef<Path>,
        map: Option<JointMap>,
    ) -> Result<MappedClip, SkeletonError> {
        MappedClip::new(&Bvh::read_file(path)?, map)
    }

    /// Canonical joint positions (cm) at the pipeline's 60 fps.
    pub fn positions_60fps(&self) -> Vec<Positions> {
        self.resolved.motion_positions(&self.motion.resample(60.0))
    }
}
