//! Joint maps: where each canonical joint is on a source rig.

use nalgebra::{UnitQuaternion, Vector3};

use crate::canonical::{JOINT_COUNT, JOINT_NAMES, canonical_index};
use crate::error::MissingJoint;
use crate::{Motion, Skeleton, SkeletonError};

/// A point of a source rig that a canonical joint takes its position from.
#[derive(Clone, Debug, PartialEq)]
pub enum SourcePoint {
    /// A joint, by its exact name.
    Joint(String),
    /// The End Site of a joint.
    EndSite(String),
    /// A point at a fixed offset in a joint's frame: for rigs whose End Sites have no length
    /// (Bandai's and the CMU 21-joint files' hands) or that have no toe joint.
    Virtual {
        /// The joint whose frame carries the point.
        joint: String,
        /// The offset in that joint's frame, in centimetres (so one map serves files of one
        /// rig saved in different units).
        offset: [f64; 3],
    },
}

impl std::fmt::Display for SourcePoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SourcePoint::Joint(name) => write!(f, "{name}"),
            SourcePoint::EndSite(name) => write!(f, "End Site of {name}"),
            SourcePoint::Virtual { joint, offset } => {
                write!(f, "{joint} + ({}, {}, {})", offset[0], offset[1], offset[2])
            }
        }
    }
}

/// How lengths in a rig's files convert to centimetres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Unit {
    /// Centimetres per file unit.
    Fixed(f64),
    /// Guessed per skeleton from its leg length ([`estimate_unit`]).
    Auto,
}

/// For each of the 21 canonical joints, the source points to try in order; the first that the
/// skeleton has is used. Also the rig's length unit.
#[derive(Clone, Debug, PartialEq)]
pub struct JointMap {
    /// A name for messages and manifests (`cmu`, `bandai`, a file name).
    pub name: String,
    /// The unit of the rig's files.
    pub unit: Unit,
    /// Candidates per canonical joint, in canonical order.
    pub points: [Vec<SourcePoint>; JOINT_COUNT],
}

/// The built-in maps, as TOML in the format [`JointMap::from_toml`] reads.
const BUILTIN: [(&str, &str); 5] = [
    ("canonical", include_str!("maps/canonical.toml")),
    ("cmu", include_str!("maps/cmu.toml")),
    ("cmu-3dsmax", include_str!("maps/cmu-3dsmax.toml")),
    ("cmu21", include_str!("maps/cmu21.toml")),
    ("bandai", include_str!("maps/bandai.toml")),
];

impl JointMap {
    /// Names of the built-in maps.
    pub fn builtin_names() -> impl Iterator<Item = &'static str> {
        BUILTIN.iter().map(|(name, _)| *name)
    }

    /// A built-in map: `canonical` (this project's own output), `cmu`, `cmu-3dsmax`,
    /// `cmu21` or `bandai`.
    pub fn builtin(name: &str) -> Option<JointMap> {
        BUILTIN.iter().find(|(n, _)| *n == name).map(|(n, text)| {
            JointMap::from_toml(text, &format!("built-in {n}")).expect("built-in maps are valid")
        })
    }

    /// The TOML text of a built-in map, as a starting point for a map of one's own.
    pub fn builtin_toml(name: &str) -> Option<&'static str> {
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, text)| *text)
    }

    /// Reads a map from TOML; `source_name` (a path) goes into error messages.
    ///
    /// ```toml
    /// name = "my-rig"
    /// unit = 1.0                     # centimetres per file unit, or "auto"
    /// [joints]
    /// Hips = "pelvis"                # a joint
    /// LeftToe = ["l_toe", { end_site = "l_foot" }]   # candidates, first found wins
    /// LeftHandEnd = { joint = "l_hand", offset = [4.5, 0, 0] }   # a virtual point
    /// # ... all 21 canonical joints
    /// ```
    pub fn from_toml(text: &str, source_name: &str) -> Result<JointMap, SkeletonError> {
        let error = |what: String| SkeletonError::MapFile {
            source_name: source_name.to_string(),
            what,
        };
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| error(e.to_string()))?;
        let mut name = source_name.to_string();
        let mut unit = Unit::Auto;
        let mut joints = None;
        for (key, value) in &table {
            match (key.as_str(), value) {
                ("name", toml::Value::String(s)) => name = s.clone(),
                ("unit", toml::Value::String(s)) if s == "auto" => unit = Unit::Auto,
                ("unit", value) => {
                    let cm = value
                        .as_float()
                        .or_else(|| value.as_integer().map(|i| i as f64))
                        .filter(|u| *u > 0.0 && u.is_finite())
                        .ok_or_else(|| {
                            error(format!(
                                "`unit` must be a positive number or \"auto\", got {value}"
                            ))
                        })?;
                    unit = Unit::Fixed(cm);
                }
                ("joints", toml::Value::Table(t)) => joints = Some(t),
                _ => {
                    return Err(error(format!(
                        "unexpected key `{key}` (expected name, unit, [joints])"
                    )));
                }
            }
        }
        let joints = joints.ok_or_else(|| error("no [joints] table".to_string()))?;
        let mut points: [Vec<SourcePoint>; JOINT_COUNT] = Default::default();
        for (key, value) in joints {
            let index = canonical_index(key).ok_or_else(|| {
                error(format!(
                    "`{key}` is not a canonical joint (expected one of {})",
                    JOINT_NAMES.join(", ")
                ))
            })?;
            let candidates = match value {
                toml::Value::Array(items) => items.iter().map(point_from_toml).collect(),
                single => point_from_toml(single).map(|p| vec![p]),
            }
            .map_err(|what| error(format!("{key}: {what}")))?;
            if candidates.is_empty() {
                return Err(error(format!("{key}: no source point given")));
            }
            points[index] = candidates;
        }
        let missing: Vec<&str> = (0..JOINT_COUNT)
            .filter(|&i| points[i].is_empty())
            .map(|i| JOINT_NAMES[i])
            .collect();
        if !missing.is_empty() {
            return Err(error(format!("no source for {}", missing.join(", "))));
        }
        Ok(JointMap { name, unit, points })
    }

    /// The map as TOML that [`JointMap::from_toml`] reads back.
    pub fn to_toml(&self) -> String {
        let mut out = format!("name = {:?}\n", self.name);
        match self.unit {
            Unit::Fixed(cm) => out.push_str(&format!("unit = {cm:?}\n")),
            Unit::Auto => out.push_str("unit = \"auto\"\n"),
        }
        out.push_str("\n[joints]\n");
        for (index, candidates) in self.points.iter().enumerate() {
            let items: Vec<String> = candidates.iter().map(point_to_toml).collect();
            let value = if items.len() == 1 {
                items[0].clone()
            } else {
                format!("[{}]", items.join(", "))
            };
            out.push_str(&format!("{} = {value}\n", JOINT_NAMES[index]));
        }
        out
    }

    /// Places every canonical joint on `skeleton`, a rig in centimetres (as
    /// [`Motion::from_bvh`] gives it with the map's unit; virtual points are in cm). Fails
    /// with every joint that found no source, what was tried and the closest names in the
    /// skeleton.
    pub fn resolve(&self, skeleton: &Skeleton) -> Result<ResolvedMap, SkeletonError> {
        let mut points = Vec::with_capacity(JOINT_COUNT);
        let mut missing = Vec::new();
        for (index, candidates) in self.points.iter().enumerate() {
            match candidates.iter().find_map(|c| locate(c, skeleton)) {
                Some(found) => points.push(found),
                None => {
                    missing.push(MissingJoint {
                        canonical: JOINT_NAMES[index],
                        tried: candidates.iter().map(ToString::to_string).collect(),
                        closest: closest_names(candidates, skeleton.names()),
                    });
                    points.push(MappedPoint {
                        joint: 0,
                        offset: Vector3::zeros(),
                        source: SourcePoint::Joint(String::new()),
                    });
                }
            }
        }
        if !missing.is_empty() {
            return Err(SkeletonError::Unmapped {
                map: self.name.clone(),
                missing,
                available: skeleton.names().to_vec(),
            });
        }
        let points: [MappedPoint; JOINT_COUNT] =
            points.try_into().expect("one point per canonical joint");
        let rigid = std::array::from_fn(|child| {
            crate::canonical::PARENTS[child]
                .is_some_and(|parent| is_rigid(skeleton, &points[parent], &points[child]))
        });
        Ok(ResolvedMap {
            name: self.name.clone(),
            points,
            rigid,
        })
    }

    /// The unit in centimetres per file unit for this skeleton (read in file units).
    pub fn unit_for(&self, skeleton_in_file_units: &Skeleton) -> f64 {
        match self.unit {
            Unit::Fixed(cm) => cm,
            Unit::Auto => estimate_unit(self, skeleton_in_file_units),
        }
    }
}

fn point_from_toml(value: &toml::Value) -> Result<SourcePoint, String> {
    match value {
        toml::Value::String(name) => Ok(SourcePoint::Joint(name.clone())),
        toml::Value::Table(table) => {
            let get_name = |key: &str| match table.get(key) {
                Some(toml::Value::String(s)) => Ok(s.clone()),
                _ => Err(format!("`{key}` must be a joint name")),
            };
            if table.contains_key("end_site") {
                if table.len() != 1 {
                    return Err("an end_site point takes no other keys".to_string());
                }
                return Ok(SourcePoint::EndSite(get_name("end_site")?));
            }
            let joint = get_name("joint")?;
            let offset = match table.get("offset") {
                Some(toml::Value::Array(items)) if items.len() == 3 => {
                    let mut offset = [0.0; 3];
                    for (slot, item) in offset.iter_mut().zip(items) {
                        *slot = item
                            .as_float()
                            .or_else(|| item.as_integer().map(|i| i as f64))
                            .ok_or("offset values must be numbers")?;
                    }
                    offset
                }
                _ => return Err("a virtual point needs `offset = [x, y, z]`".to_string()),
            };
            if table.len() != 2 {
                return Err("a virtual point takes `joint` and `offset` only".to_string());
            }
            Ok(SourcePoint::Virtual { joint, offset })
        }
        other => Err(format!(
            "expected a joint name, {{ end_site = ... }} or {{ joint = ..., offset = [...] }}, got {other}"
        )),
    }
}

pub(crate) fn point_to_toml(point: &SourcePoint) -> String {
    match point {
        SourcePoint::Joint(name) => format!("{name:?}"),
        SourcePoint::EndSite(name) => format!("{{ end_site = {name:?} }}"),
        SourcePoint::Virtual { joint, offset } => format!(
            "{{ joint = {joint:?}, offset = [{:?}, {:?}, {:?}] }}",
            offset[0], offset[1], offset[2]
        ),
    }
}

/// Where a source point is on a skeleton, if it has it.
fn locate(point: &SourcePoint, skeleton: &Skeleton) -> Option<MappedPoint> {
    let (joint, offset) = match point {
        SourcePoint::Joint(name) => (skeleton.index_of(name)?, Vector3::zeros()),
        SourcePoint::EndSite(name) => {
            let joint = skeleton.index_of(name)?;
            (joint, skeleton.end_sites()[joint]?)
        }
        SourcePoint::Virtual { joint, offset } => {
            (skeleton.index_of(joint)?, Vector3::from(*offset))
        }
    };
    Some(MappedPoint {
        joint,
        offset,
        source: point.clone(),
    })
}

/// Whether the distance between two mapped points stays the same whatever the rig's joints
/// do: true when the only rotations between them turn the whole bone about its start.
fn is_rigid(skeleton: &Skeleton, parent: &MappedPoint, child: &MappedPoint) -> bool {
    // The path of joints from just below the parent's joint down to the child's joint.
    let mut path: Vec<usize> = Vec::new();
    let mut j = child.joint;
    while j != parent.joint {
        path.push(j);
        match skeleton.parents()[j] {
            Some(p) => j = p,
            None => return false,
        }
    }
    path.reverse();
    // d = t1 + R1 (t2 + R2 (... + Rm offset)) - parent.offset, in the parent joint's frame.
    // Rotation i matters if what it turns is non-zero; the norm is kept when every rotation
    // that matters is preceded only by zero translations and the parent point is the joint.
    let zero = |v: &Vector3<f64>| v.norm() < 1e-9;
    let turned_nonzero: Vec<bool> = (0..path.len())
        .map(|i| {
            path[i + 1..].iter().any(|&k| !zero(&skeleton.offsets()[k])) || !zero(&child.offset)
        })
        .collect();
    let last_mattering = turned_nonzero.iter().rposition(|&m| m);
    // The parent joint's own rotation turns the whole difference, which keeps its norm.
    match last_mattering {
        None => true,
        Some(a) => zero(&parent.offset) && path[..=a].iter().all(|&k| zero(&skeleton.offsets()[k])),
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut diagonal = row[0];
        row[0] = i;
        for j in 1..=b.len() {
            let above = row[j];
            row[j] = (row[j] + 1)
                .min(row[j - 1] + 1)
                .min(diagonal + usize::from(a[i - 1] != b[j - 1]));
            diagonal = above;
        }
    }
    row[b.len()]
}

/// Up to three skeleton names closest to what the map tried.
fn closest_names(candidates: &[SourcePoint], names: &[String]) -> Vec<String> {
    let wanted: Vec<&str> = candidates
        .iter()
        .map(|c| match c {
            SourcePoint::Joint(n) | SourcePoint::EndSite(n) => n.as_str(),
            SourcePoint::Virtual { joint, .. } => joint.as_str(),
        })
        .collect();
    let mut scored: Vec<(usize, &String)> = names
        .iter()
        .map(|n| {
            (
                wanted
                    .iter()
                    .map(|w| edit_distance(w, n))
                    .min()
                    .unwrap_or(usize::MAX),
                n,
            )
        })
        .filter(|(d, n)| *d <= (n.len() / 2).max(3))
        .collect();
    scored.sort();
    scored.into_iter().take(3).map(|(_, n)| n.clone()).collect()
}

/// A canonical joint's place on the rig: `offset` in the frame of source joint `joint`.
#[derive(Clone, Debug, PartialEq)]
pub struct MappedPoint {
    /// Index of the source joint.
    pub joint: usize,
    /// Offset in that joint's frame (skeleton units); zero for the joint itself.
    pub offset: Vector3<f64>,
    /// What the map said.
    pub source: SourcePoint,
}

/// A joint map placed on one skeleton: computes canonical joint positions from its poses.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedMap {
    /// The map's name.
    pub name: String,
    /// Where each canonical joint is.
    pub points: [MappedPoint; JOINT_COUNT],
    /// Per canonical bone (by child joint): whether the rig keeps its length fixed whatever
    /// the pose (false where a helper joint between the two, such as a clavicle, moves).
    pub rigid: [bool; JOINT_COUNT],
}

impl ResolvedMap {
    /// Canonical joint positions from the rig's world positions and rotations of one pose.
    pub fn canonical_positions(
        &self,
        positions: &[Vector3<f64>],
        rotations: &[UnitQuaternion<f64>],
    ) -> [Vector3<f64>; JOINT_COUNT] {
        std::array::from_fn(|i| {
            let point = &self.points[i];
            positions[point.joint] + rotations[point.joint] * point.offset
        })
    }

    /// Canonical joint positions at every frame of a motion of the mapped skeleton.
    pub fn motion_positions(&self, motion: &Motion) -> Vec<[Vector3<f64>; JOINT_COUNT]> {
        let skeleton = motion.skeleton();
        let n = skeleton.len();
        let mut positions = vec![Vector3::zeros(); n];
        let mut rotations = vec![UnitQuaternion::identity(); n];
        (0..motion.frame_count())
            .map(|f| {
                skeleton.forward_kinematics_into(
                    motion.translations(f),
                    motion.rotations(f),
                    &mut positions,
                    &mut rotations,
                );
                self.canonical_positions(&positions, &rotations)
            })
            .collect()
    }

    /// Source joints no canonical joint is placed on (helpers, fingers), by name.
    pub fn unmapped_joints<'a>(&self, skeleton: &'a Skeleton) -> Vec<&'a str> {
        let used: std::collections::HashSet<usize> = self
            .points
            .iter()
            .filter(|p| matches!(p.source, SourcePoint::Joint(_)))
            .map(|p| p.joint)
            .collect();
        (0..skeleton.len())
            .filter(|j| !used.contains(j))
            .map(|j| skeleton.names()[j].as_str())
            .collect()
    }
}

/// Guesses centimetres per file unit from the rest pose's thigh plus shin length, against an
/// adult's 85 cm: the nearest of cm, m, mm, inches and CMU units (5.6444 cm).
pub fn estimate_unit(map: &JointMap, skeleton_in_file_units: &Skeleton) -> f64 {
    // Only joints' positions are used, so the file's units do not matter here.
    let Ok(resolved) = map.resolve(skeleton_in_file_units) else {
        return 1.0;
    };
    let rest = skeleton_in_file_units.rest_positions();
    let rotations = vec![UnitQuaternion::identity(); skeleton_in_file_units.len()];
    let p = resolved.canonical_positions(&rest, &rotations);
    use crate::canonical::joint::*;
    nearest_unit((p[LEFT_LEG] - p[LEFT_UP_LEG]).norm() + (p[LEFT_FOOT] - p[LEFT_LEG]).norm())
}

/// The unit (cm per file unit) among cm, m, mm, inches and CMU units that makes a thigh plus
/// shin of `leg` file units nearest an adult's 85 cm; 1 when `leg` is no length.
pub(crate) fn nearest_unit(leg: f64) -> f64 {
    const CANDIDATES: [f64; 5] = [1.0, 100.0, 0.1, 2.54, 5.6444];
    if !(leg > 0.0 && leg.is_finite()) {
        return 1.0;
    }
    let score = |u: f64| (leg * u / 85.0).ln().abs();
    *CANDIDATES
        .iter()
        .min_by(|a, b| score(**a).total_cmp(&score(**b)))
        .expect("candidates")
}
