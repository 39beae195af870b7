//! Guessing a joint map from a rig's joint names and structure.
//!
//! First the built-in maps are tried; a rig none of them fits is read by name (foot, knee,
//! hand, elbow, head, neck, spine, with left/right in any of the usual spellings) and by
//! structure: the thigh is the knee's parent, the hips the common ancestor of the thighs, the
//! upper spine the common ancestor of the arms.

use crate::canonical::{JOINT_COUNT, joint};
use crate::joint_map::{JointMap, SourcePoint, Unit};
use crate::{Skeleton, SkeletonError};

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Side {
    Left,
    Right,
}

/// The name without a namespace (`mixamorig:`), lower case, without separators.
fn normalized(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name);
    base.chars()
        .filter(|c| !matches!(c, '_' | '.' | ' ' | '-'))
        .flat_map(char::to_lowercase)
        .collect()
}

fn side(name: &str) -> Option<Side> {
    let base = name.rsplit(':').next().unwrap_or(name);
    let lower = base.to_lowercase();
    if lower.contains("left") {
        return Some(Side::Left);
    }
    if lower.contains("right") {
        return Some(Side::Right);
    }
    for (mark, side) in [('l', Side::Left), ('r', Side::Right)] {
        let suffixed = ['_', '.', ' ', '-']
            .iter()
            .any(|sep| lower.ends_with(&format!("{sep}{mark}")));
        let prefixed = ['_', '.', ' ', '-']
            .iter()
            .any(|sep| lower.starts_with(&format!("{mark}{sep}")));
        // `LHipJoint`, `RThumb`: a capital L or R before another capital.
        let mut chars = base.chars();
        let capital = chars.next() == Some(mark.to_ascii_uppercase())
            && chars.next().is_some_and(char::is_uppercase);
        if suffixed || prefixed || capital {
            return Some(side);
        }
    }
    None
}

fn is_finger(n: &str) -> bool {
    ["index", "middle", "ring", "pinky", "thumb", "finger"]
        .iter()
        .any(|k| n.contains(k))
}

fn is_foot(n: &str) -> bool {
    (n.contains("foot") || n.contains("ankle")) && !n.contains("toe")
}

fn is_hand(n: &str) -> bool {
    (n.contains("hand") || n.contains("wrist")) && !is_finger(n) && !n.ends_with("end")
}

struct Rig<'a> {
    skeleton: &'a Skeleton,
    normalized: Vec<String>,
}

impl Rig<'_> {
    fn name(&self, j: usize) -> String {
        self.skeleton.names()[j].clone()
    }

    fn find(&self, side_wanted: Side, test: impl Fn(&str) -> bool) -> Option<usize> {
        (0..self.skeleton.len()).find(|&j| {
            side(&self.skeleton.names()[j]) == Some(side_wanted) && test(&self.normalized[j])
        })
    }

    fn parent(&self, j: usize) -> Option<usize> {
        self.skeleton.parents()[j]
    }

    fn common_ancestor(&self, a: usize, b: usize) -> Option<usize> {
        let above_a: Vec<usize> = self.skeleton.ancestors(a).collect();
        self.skeleton.ancestors(b).find(|j| above_a.contains(j))
    }

    /// Joints strictly between `top` and `bottom` on the path down from `top`.
    fn between(&self, top: usize, bottom: usize) -> Vec<usize> {
        let mut path: Vec<usize> = self
            .skeleton
            .ancestors(bottom)
            .skip(1)
            .take_while(|&j| j != top)
            .collect();
        path.reverse();
        path
    }

    fn has_length(&self, j: usize) -> bool {
        self.skeleton.offsets()[j].norm() > 1e-9
    }

    /// Where a limb ends beyond `joint` (a foot or a hand): its first child with length (a
    /// middle or index finger preferred), else its End Site, else a virtual point continuing
    /// the bone into it by `fraction` of its length.
    fn limb_end(&self, joint: usize, fraction: f64) -> SourcePoint {
        let children: Vec<usize> = self.skeleton.children(joint).collect();
        let preferred = children
            .iter()
            .copied()
            .find(|&c| {
                self.normalized[c].contains("middle") || self.normalized[c].contains("index")
            })
            .or_else(|| children.first().copied());
        if let Some(mut child) = preferred {
            // Skip a zero-length helper (CMU's LeftFingerBase) to the finger beyond it.
            if !self.has_length(child) {
                if let Some(next) = self.skeleton.children(child).next() {
                    child = next;
                }
            }
            if self.has_length(child) {
                return SourcePoint::Joint(self.name(child));
            }
        }
        if self.skeleton.end_sites()[joint].is_some_and(|e| e.norm() > 1e-9) {
            return SourcePoint::EndSite(self.name(joint));
        }
        let offset = self.skeleton.offsets()[joint] * fraction;
        SourcePoint::Virtual {
            joint: self.name(joint),
            offset: offset.into(),
        }
    }
}

impl JointMap {
    /// A map for a rig read in file units: the first built-in map that fits it, else one read
    /// from its joint names and structure (named `guess`, unit guessed from the leg length,
    /// virtual points in cm). Show the result
    /// to the user ([`JointMap::to_toml`]) so a wrong guess can be corrected in a file.
    pub fn guess(skeleton: &Skeleton) -> Result<JointMap, SkeletonError> {
        for name in ["canonical", "cmu", "cmu21", "bandai", "cmu-3dsmax"] {
            let map = JointMap::builtin(name).expect("built-in");
            if map.resolve(skeleton).is_ok() {
                return Ok(map);
            }
        }
        guess_from_names(skeleton)
    }
}

fn guess_from_names(skeleton: &Skeleton) -> Result<JointMap, SkeletonError> {
    let rig = Rig {
        skeleton,
        normalized: skeleton.names().iter().map(|n| normalized(n)).collect(),
    };
    let mut points: [Vec<SourcePoint>; JOINT_COUNT] = Default::default();
    let mut problems: Vec<String> = Vec::new();
    let mut ups = [None; 2];
    let mut arms = [None; 2];
    let sides = [(Side::Left, 0usize), (Side::Right, 1usize)];
    for (side_wanted, s) in sides {
        let [up_leg, leg, foot, toe] = joint::LEGS[s];
        match rig.find(side_wanted, is_foot) {
            Some(f) => {
                let knee = rig.parent(f);
                let hip = knee.and_then(|k| rig.parent(k));
                if let (Some(k), Some(h)) = (knee, hip) {
                    points[foot] = vec![SourcePoint::Joint(rig.name(f))];
                    points[leg] = vec![SourcePoint::Joint(rig.name(k))];
                    points[up_leg] = vec![SourcePoint::Joint(rig.name(h))];
                    points[toe] = vec![rig.limb_end(f, 0.3)];
                    ups[s] = Some(h);
                } else {
                    problems.push(format!(
                        "the {side_wanted:?} foot `{}` has no knee and hip above it",
                        rig.name(f)
                    ));
                }
            }
            None => problems.push(format!("no {side_wanted:?} foot or ankle")),
        }
        let [arm, fore_arm, hand, hand_end] = joint::ARMS[s];
        match rig.find(side_wanted, is_hand) {
            Some(h) => {
                let elbow = rig.parent(h);
                let shoulder = elbow.and_then(|e| rig.parent(e));
                if let (Some(e), Some(a)) = (elbow, shoulder) {
                    points[hand] = vec![SourcePoint::Joint(rig.name(h))];
                    points[fore_arm] = vec![SourcePoint::Joint(rig.name(e))];
                    points[arm] = vec![SourcePoint::Joint(rig.name(a))];
                    points[hand_end] = vec![rig.limb_end(h, 0.2)];
                    arms[s] = Some(a);
                } else {
                    problems.push(format!(
                        "the {side_wanted:?} hand `{}` has no elbow and shoulder above it",
                        rig.name(h)
                    ));
                }
            }
            None => problems.push(format!("no {side_wanted:?} hand or wrist")),
        }
    }
    let hips = match ups {
        [Some(l), Some(r)] => rig.common_ancestor(l, r),
        _ => None,
    };
    let chest = match arms {
        [Some(l), Some(r)] => rig.common_ancestor(l, r),
        _ => None,
    };
    if let (Some(hips), Some(chest)) = (hips, chest) {
        points[joint::HIPS] = vec![SourcePoint::Joint(rig.name(hips))];
        points[joint::SPINE1] = vec![SourcePoint::Joint(rig.name(chest))];
        let spine_path = rig.between(hips, chest);
        let spine = spine_path
            .iter()
            .copied()
            .find(|&j| rig.normalized[j].contains("spine"))
            .or_else(|| spine_path.first().copied());
        points[joint::SPINE] = vec![match spine {
            Some(j) => SourcePoint::Joint(rig.name(j)),
            // No joint between: a virtual point halfway up to the chest.
            None => SourcePoint::Virtual {
                joint: rig.name(hips),
                offset: (skeleton.offsets()[chest] * 0.5).into(),
            },
        }];
        let head = (chest + 1..skeleton.len()).find(|&j| {
            rig.normalized[j].contains("head")
                && skeleton.ancestors(j).any(|a| a == chest)
                && side(&skeleton.names()[j]).is_none()
        });
        match head {
            Some(head) => {
                points[joint::HEAD] = vec![SourcePoint::Joint(rig.name(head))];
                let neck_path = rig.between(chest, head);
                let neck = neck_path
                    .iter()
                    .rev()
                    .copied()
                    .find(|&j| rig.normalized[j].contains("neck"))
                    .or_else(|| neck_path.last().copied());
                match neck {
                    Some(n) => points[joint::NECK] = vec![SourcePoint::Joint(rig.name(n))],
                    None => problems.push(format!(
                        "no neck between `{}` and `{}`",
                        rig.name(chest),
                        rig.name(head)
                    )),
                }
            }
            None => problems.push(format!("no head below `{}`", rig.name(chest))),
        }
    } else {
        problems.push("no common hips above both thighs, or no chest above both arms".to_string());
    }
    if !problems.is_empty() {
        return Err(SkeletonError::MapFile {
            source_name: "guess".to_string(),
            what: format!(
                "no built-in map fits and the joint names do not say enough: {}; write a TOML map \
                 (see `JointMap::builtin_toml`)",
                problems.join("; ")
            ),
        });
    }
    let mut map = JointMap {
        name: "guess".to_string(),
        unit: Unit::Auto,
        points,
    };
    // Virtual points were measured in the file's units; maps hold them in centimetres.
    let unit = map.unit_for(skeleton);
    for point in map.points.iter_mut().flatten() {
        if let SourcePoint::Virtual { offset, .. } = point {
            *offset = offset.map(|v| v * unit);
        }
    }
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_in_the_usual_spellings() {
        for name in [
            "LeftArm",
            "mixamorig:LeftHand",
            "Hand_L",
            "hand.l",
            "l_hand",
            "LHipJoint",
        ] {
            assert_eq!(side(name), Some(Side::Left), "{name}");
        }
        for name in ["RightArm", "Foot_R", "r_foot", "RThumb", "foot.R"] {
            assert_eq!(side(name), Some(Side::Right), "{name}");
        }
        for name in ["Hips", "Spine1", "LowerBack", "Neck", "Head"] {
            assert_eq!(side(name), None, "{name}");
        }
    }
}
