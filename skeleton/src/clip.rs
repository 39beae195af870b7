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
            None => match JointMap::guess(&file_skeleton) {
                Ok(map) => map,
                // The first frame tells left from right where names and rest pose cannot; it
                // costs the motion read a second time, so only a rig that needs it pays.
                Err(_) if bvh.frame_count() > 0 => {
                    let (positions, rotations) = Motion::from_bvh(bvh, 1.0)?.pose(0);
                    JointMap::guess_in_pose(&file_skeleton, Some((&positions, &rotations)))?
                }
                Err(error) => return Err(error),
            },
        };
        let unit = map.unit_for(&file_skeleton);
        let motion = Motion::from_bvh(bvh, unit)?;
        let resolved = map.resolve(motion.skeleton())?;
        check_body(&map, &motion, &resolved)?;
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

/// A rig whose canonical bones have no length would retarget "successfully" into garbage (and
/// be put into datasets): refuse it, saying what was found. Checked on the first frame, since
/// position channels may replace zero offsets (Bandai's 6-channel joints).
/// (BVH values are finite: mocap-io refuses NaN and infinities.)
fn check_body(
    map: &JointMap,
    motion: &Motion,
    resolved: &ResolvedMap,
) -> Result<(), SkeletonError> {
    use crate::canonical::{PARENTS, joint};
    let (positions, rotations) = if motion.frame_count() > 0 {
        motion.pose(0)
    } else {
        let rest = motion.skeleton().rest_positions();
        let rotations = vec![nalgebra::UnitQuaternion::identity(); rest.len()];
        (rest, rotations)
    };
    let p = resolved.canonical_positions(&positions, &rotations);
    let bone = |child: usize| (p[child] - p[PARENTS[child].expect("a bone")]).norm();
    let total: f64 = (1..p.len()).map(bone).sum();
    let no_body = |what: String| SkeletonError::NoBody {
        map: map.name.clone(),
        what,
    };
    if total <= 1e-6 {
        return Err(no_body(format!(
            "all {} of its joints stand at one point{} (every offset zero?)",
            motion.skeleton().len(),
            if motion.frame_count() > 0 {
                " on the first frame"
            } else {
                ""
            }
        )));
    }
    for (name, [up_leg, leg, foot, _]) in [("left", joint::LEGS[0]), ("right", joint::LEGS[1])] {
        let length = bone(leg) + bone(foot);
        if length <= 1e-3 * total {
            return Err(no_body(format!(
                "its {name} leg (`{}` to `{}`) has length {length:.3} cm, against {total:.1} cm \
                 of bones in all",
                resolved.points[up_leg].source, resolved.points[foot].source
            )));
        }
    }
    Ok(())
}
