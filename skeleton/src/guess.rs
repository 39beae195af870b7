//! Guessing a joint map from a rig's joint names and structure.
//!
//! First the built-in maps are tried; a rig none of them fits is read by name (foot, knee,
//! hand, elbow, head, neck, spine, with left/right in any of the usual spellings: `Left`,
//! `L_`, `_l`, `.L`, `_L_`, `LThigh`, `lThigh`) and by structure: the knee is the foot's
//! parent and the thigh the knee's (twist, share and roll helpers passed over), the hips the
//! common ancestor of the thighs, the upper spine the common ancestor of the arms, the head
//! the end of the unsided chain above it. Missing joints become virtual points: no hand, the
//! forearm's End Site; no neck, halfway from the upper spine to the head; a single spine
//! joint, a Spine halfway from the hips; no toe, a point ahead of the ankle at the reference's
//! foot proportion. A rig the guess cannot read whole still gets a [`MapDraft`]: what was
//! found, what is missing, and a TOML map to complete.

use nalgebra::{UnitQuaternion, Vector3};

use crate::canonical::{JOINT_COUNT, JOINT_NAMES, joint};
use crate::joint_map::{JointMap, SourcePoint, Unit, nearest_unit, point_to_toml};
use crate::{Skeleton, SkeletonError};

mod structure;

/// A pose of a rig: every joint's world position and world rotation.
pub type Pose<'a> = (&'a [Vector3<f64>], &'a [UnitQuaternion<f64>]);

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
    const SEPARATORS: [char; 4] = ['_', '.', ' ', '-'];
    for (mark, side) in [('l', Side::Left), ('r', Side::Right)] {
        let suffixed = SEPARATORS
            .iter()
            .any(|sep| lower.ends_with(&format!("{sep}{mark}")));
        let prefixed = SEPARATORS
            .iter()
            .any(|sep| lower.starts_with(&format!("{mark}{sep}")));
        // `CC_Base_L_Thigh`, `thigh.L.001`: the mark between separators.
        let infixed = SEPARATORS.iter().any(|a| {
            SEPARATORS
                .iter()
                .any(|b| lower.contains(&format!("{a}{mark}{b}")))
        });
        // `LHipJoint`, `RThumb` (CMU, OptiTrack), `lThigh`, `rShin` (DAZ): L or R in either
        // case before a capital.
        let mut chars = base.chars();
        let marked = chars.next().is_some_and(|c| c.to_ascii_lowercase() == mark)
            && chars.next().is_some_and(char::is_uppercase);
        if suffixed || prefixed || infixed || marked {
            return Some(side);
        }
    }
    None
}

/// Joints that sit in a limb's chain without being one of its canonical joints.
fn is_helper(n: &str) -> bool {
    ["twist", "share", "roll"].iter().any(|k| n.contains(k))
}

/// The joint between the upper arm and the hand, by name: `forearm`, `lowerarm`, `elbow`,
/// OptiTrack's `LFArm`.
fn is_forearm(n: &str) -> bool {
    !is_helper(n)
        && (n.contains("forearm")
            || n.contains("lowerarm")
            || n.contains("elbow")
            || n.ends_with("farm"))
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

    /// The next joint up a limb's chain: the parent, past twist, share and roll helpers.
    fn limb_parent(&self, j: usize) -> Option<usize> {
        let mut up = self.parent(j)?;
        while is_helper(&self.normalized[up]) {
            up = self.parent(up)?;
        }
        Some(up)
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

    /// Where a limb ends beyond `joint` (a foot or a hand): a child with length, else its
    /// End Site; `None` for a leaf with no length. Which child: read by names, a middle or
    /// index finger, else the first; read by structure, the one that goes furthest along the
    /// bone into `joint` (a finger, not the thumb).
    fn limb_end(&self, joint: usize, reading: Reading) -> Option<SourcePoint> {
        // Past a zero-length helper (CMU's LeftFingerBase) to the joint beyond it.
        let past_helper = |child: usize| {
            if self.has_length(child) {
                return child;
            }
            self.skeleton.children(child).next().unwrap_or(child)
        };
        let children: Vec<usize> = self.skeleton.children(joint).map(past_helper).collect();
        let preferred = match reading {
            Reading::Names => children
                .iter()
                .copied()
                .find(|&c| {
                    // `middle`, Character Creator's `Mid1`, or the index finger.
                    self.normalized[c].contains("mid") || self.normalized[c].contains("index")
                })
                .or_else(|| children.first().copied()),
            Reading::Structure => {
                let along = self.skeleton.offsets()[joint].normalize();
                let rest = self.skeleton.rest_positions();
                children
                    .iter()
                    .copied()
                    .filter(|&c| self.has_length(c))
                    .max_by(|&a, &b| {
                        let ahead = |c: usize| (rest[c] - rest[joint]).dot(&along);
                        ahead(a).total_cmp(&ahead(b))
                    })
            }
        };
        if let Some(child) = preferred.filter(|&c| self.has_length(c)) {
            return Some(SourcePoint::Joint(self.name(child)));
        }
        if self.skeleton.end_sites()[joint].is_some_and(|e| e.norm() > 1e-9) {
            return Some(SourcePoint::EndSite(self.name(joint)));
        }
        None
    }

    /// Of the joints strictly between a chain's first joint and `end` (`path`, in order), the
    /// one whose distance along the chain, as a share of the chain's length, is nearest
    /// `share`.
    fn at_proportion(&self, path: &[usize], end: usize, share: f64) -> Option<usize> {
        let length = |j: usize| self.skeleton.offsets()[j].norm();
        let total: f64 = path.iter().map(|&j| length(j)).sum::<f64>() + length(end);
        let mut along = 0.0;
        path.iter()
            .map(|&j| {
                along += length(j);
                (j, (along / total.max(1e-12) - share).abs())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(j, _)| j)
    }

    /// A virtual point continuing the bone into `joint` by `fraction` of its length.
    fn continued(&self, joint: usize, fraction: f64) -> SourcePoint {
        SourcePoint::Virtual {
            joint: self.name(joint),
            offset: (self.skeleton.offsets()[joint] * fraction).into(),
        }
    }
}

/// The reference body's hand (wrist to finger) over its forearm, both sides' mean (0.19):
/// how far beyond the wrist a rig with no finger and no hand End Site ends its hand.
fn reference_hand_over_forearm() -> f64 {
    let reference = crate::Body::reference();
    let side =
        |[_, _, hand, hand_end]: [usize; 4]| reference.length(hand_end) / reference.length(hand);
    0.5 * (side(joint::ARMS[0]) + side(joint::ARMS[1]))
}

/// How far up the reference body's spine, from the hips to the chest (Spine1), its Spine
/// joint sits: where a rig read by structure gets its Spine among the joints between.
fn reference_spine_share() -> f64 {
    let reference = crate::Body::reference();
    let (low, high) = (
        reference.length(joint::SPINE),
        reference.length(joint::SPINE1),
    );
    low / (low + high)
}

/// How far up the reference body's neck, from the chest to the head, its Neck joint sits.
fn reference_neck_share() -> f64 {
    let reference = crate::Body::reference();
    let (low, high) = (reference.length(joint::NECK), reference.length(joint::HEAD));
    low / (low + high)
}

/// The reference body's foot (ankle to toe) over its shin: how far ahead of the ankle a rig
/// with no toe gets its virtual one.
fn reference_foot_over_shin() -> f64 {
    let reference = crate::Body::reference();
    reference.length(joint::LEFT_TOE) / reference.length(joint::LEFT_FOOT)
}

/// What the guess read from a rig, whole or not: for each canonical joint the source point
/// found (empty where none was), and what is missing. A complete draft is a map
/// ([`MapDraft::into_map`]); an incomplete one is the starting point of a map file
/// ([`MapDraft::to_toml`]), which `inspect --print-map` prints.
#[derive(Clone, Debug, PartialEq)]
pub struct MapDraft {
    /// The point found per canonical joint (at most one), in canonical order; virtual
    /// offsets in centimetres when [`MapDraft::unit`] is known, else in file units.
    pub points: [Vec<SourcePoint>; JOINT_COUNT],
    /// Centimetres per file unit, guessed from a leg's length when a leg was found.
    pub unit: Option<f64>,
    /// What could not be found, one sentence each.
    pub problems: Vec<String>,
    /// Virtual points the draft made where the rig has no joint, with how: `Spine halfway
    /// from Hips to Chest`.
    pub virtual_points: Vec<String>,
    /// Whether the limbs were read from the rig's structure (its names did not give them).
    pub by_structure: bool,
}

impl MapDraft {
    /// The map, if nothing is missing; else the error that lists what is.
    pub fn into_map(self) -> Result<JointMap, SkeletonError> {
        if !self.problems.is_empty() {
            return Err(SkeletonError::MapFile {
                source_name: "guess".to_string(),
                what: format!(
                    "no built-in map fits and the joint names do not say enough: {}; write a \
                     TOML map (`mocap inspect CLIP --print-map` prints a draft to complete)",
                    self.problems.join("; ")
                ),
            });
        }
        Ok(JointMap {
            name: "guess".to_string(),
            unit: Unit::Auto,
            points: self.points,
        })
    }

    /// The draft as a TOML map file: the joints found as they would be written, the missing
    /// ones as commented `TODO` lines to fill in with one of the rig's joint names.
    pub fn to_toml(&self) -> String {
        let mut out = String::from("name = \"my-rig\"\n");
        match self.unit {
            Some(cm) => out.push_str(&format!("unit = {cm:?}\n")),
            None => out.push_str("unit = \"auto\"\n"),
        }
        if !self.problems.is_empty() {
            out.push_str("# Not found by the guess:\n");
            for problem in &self.problems {
                out.push_str(&format!("#   {problem}\n"));
            }
        }
        out.push_str("\n[joints]\n");
        for (index, candidates) in self.points.iter().enumerate() {
            match candidates.first() {
                Some(point) => {
                    out.push_str(&format!(
                        "{} = {}\n",
                        JOINT_NAMES[index],
                        point_to_toml(point)
                    ));
                }
                None => out.push_str(&format!(
                    "# TODO {} = \"a joint of the rig\"\n",
                    JOINT_NAMES[index]
                )),
            }
        }
        out
    }
}

impl JointMap {
    /// A map for a rig read in file units: the first built-in map that fits it, else one read
    /// from its joint names and structure (named `guess`, unit guessed from the leg length,
    /// virtual points in cm). Show the result
    /// to the user ([`JointMap::to_toml`]) so a wrong guess can be corrected in a file.
    pub fn guess(skeleton: &Skeleton) -> Result<JointMap, SkeletonError> {
        JointMap::guess_in_pose(skeleton, None)
    }

    /// [`JointMap::guess`], with a pose of the rig (its world positions and rotations, as
    /// [`crate::Motion::pose`] gives them) to tell left from right by when the names do not
    /// and the rest pose cannot (a rig whose zero rotations fold it along one line, as
    /// Bandai's do).
    pub fn guess_in_pose(
        skeleton: &Skeleton,
        pose: Option<Pose<'_>>,
    ) -> Result<JointMap, SkeletonError> {
        for name in ["canonical", "cmu", "cmu21", "bandai", "cmu-3dsmax"] {
            let map = JointMap::builtin(name).expect("built-in");
            if map.resolve(skeleton).is_ok() {
                return Ok(map);
            }
        }
        draft_from_names(skeleton, pose).into_map()
    }

    /// The map read from the joint names and structure alone, built-in maps not tried.
    pub fn guess_from_names(skeleton: &Skeleton) -> Result<JointMap, SkeletonError> {
        JointMap::draft(skeleton, None).into_map()
    }

    /// What the names and structure of a rig (read in file units) say, complete or not; the
    /// pose as for [`JointMap::guess_in_pose`].
    pub fn draft(skeleton: &Skeleton, pose: Option<Pose<'_>>) -> MapDraft {
        draft_from_names(skeleton, pose)
    }
}

/// A leg as the guess read it: the joints at the top of the thigh, at the knee and at the ankle.
#[derive(Clone, Copy, Debug)]
struct Leg {
    hip: usize,
    knee: usize,
    ankle: usize,
}

/// Where an arm's wrist is: a joint, or the forearm's End Site (a rig cut at the wrist).
#[derive(Clone, Copy, Debug)]
enum Wrist {
    Joint(usize),
    ForearmEnd,
}

/// An arm as the guess read it: the joints at the shoulder and the elbow, and the wrist.
#[derive(Clone, Copy, Debug)]
struct Arm {
    shoulder: usize,
    elbow: usize,
    wrist: Wrist,
}

/// The four limbs, left first, as far as they were found, and why any was not.
#[derive(Debug, Default)]
struct Limbs {
    legs: [Option<Leg>; 2],
    arms: [Option<Arm>; 2],
    problems: Vec<String>,
}

/// The limbs the joint names give: a foot and a hand (or, with no hand, a forearm) of each
/// side, and the joints above them up the chain.
fn limbs_by_name(rig: &Rig<'_>) -> Limbs {
    let mut limbs = Limbs::default();
    let sides = [(Side::Left, 0usize), (Side::Right, 1usize)];
    for (side_wanted, s) in sides {
        match rig.find(side_wanted, is_foot) {
            Some(f) => {
                let knee = rig.limb_parent(f);
                let hip = knee.and_then(|k| rig.limb_parent(k));
                if let (Some(knee), Some(hip)) = (knee, hip) {
                    limbs.legs[s] = Some(Leg {
                        hip,
                        knee,
                        ankle: f,
                    });
                } else {
                    limbs.problems.push(format!(
                        "the {side_wanted:?} foot `{}` has no knee and hip above it",
                        rig.name(f)
                    ));
                }
            }
            None => limbs
                .problems
                .push(format!("no {side_wanted:?} foot or ankle")),
        }
        match rig.find(side_wanted, is_hand) {
            Some(h) => {
                let elbow = rig.limb_parent(h);
                let shoulder = elbow.and_then(|e| rig.limb_parent(e));
                if let (Some(elbow), Some(shoulder)) = (elbow, shoulder) {
                    limbs.arms[s] = Some(Arm {
                        shoulder,
                        elbow,
                        wrist: Wrist::Joint(h),
                    });
                } else {
                    limbs.problems.push(format!(
                        "the {side_wanted:?} hand `{}` has no elbow and shoulder above it",
                        rig.name(h)
                    ));
                }
            }
            // No hand (a rig cut at the wrist): the forearm's End Site is the wrist.
            None => match rig.find(side_wanted, is_forearm) {
                Some(e) => match (rig.limb_parent(e), rig.skeleton.end_sites()[e]) {
                    (Some(shoulder), Some(wrist)) if wrist.norm() > 1e-9 => {
                        limbs.arms[s] = Some(Arm {
                            shoulder,
                            elbow: e,
                            wrist: Wrist::ForearmEnd,
                        });
                    }
                    _ => limbs.problems.push(format!(
                        "no {side_wanted:?} hand or wrist, and the forearm `{}` has no End Site \
                         or no upper arm above it",
                        rig.name(e)
                    )),
                },
                None => limbs
                    .problems
                    .push(format!("no {side_wanted:?} hand, wrist or forearm")),
            },
        }
    }
    limbs
}

/// What the names say; where they do not give all four limbs, what the structure says (see
/// [`structure`]); where neither does, the names' partial reading with both reasons.
fn draft_from_names(skeleton: &Skeleton, pose: Option<Pose<'_>>) -> MapDraft {
    let rig = Rig {
        skeleton,
        normalized: skeleton.names().iter().map(|n| normalized(n)).collect(),
    };
    let by_name = limbs_by_name(&rig);
    if by_name.problems.is_empty() {
        return draft_from_limbs(&rig, by_name, Reading::Names);
    }
    match structure::limbs(skeleton, pose) {
        Ok(found) => draft_from_limbs(&rig, found, Reading::Structure),
        Err(why) => {
            let mut draft = draft_from_limbs(&rig, by_name, Reading::Names);
            draft.problems.push(format!(
                "and the rig's structure does not say either: {why}"
            ));
            draft
        }
    }
}

/// How the limbs were read, which decides how the joints between them are chosen: by name
/// (`spine`, `neck`, `head`) or by the reference body's proportions.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Reading {
    Names,
    Structure,
}

fn draft_from_limbs(rig: &Rig<'_>, limbs: Limbs, reading: Reading) -> MapDraft {
    let mut draft = Filling {
        rig,
        reading,
        points: Default::default(),
        problems: limbs.problems.clone(),
        virtual_points: Vec::new(),
    };
    let toeless = draft.limbs(&limbs);
    let ups = limbs.legs.map(|leg| leg.map(|l| l.hip));
    let shoulders = limbs.arms.map(|arm| arm.map(|a| a.shoulder));
    draft.torso(ups, shoulders);
    draft.virtual_toes(&limbs.legs, toeless);
    // The unit from the leg, as `estimate_unit` finds it; virtual points were measured in
    // the file's units and maps hold them in centimetres.
    let rest = rig.skeleton.rest_positions();
    let unit = limbs.legs.iter().flatten().next().map(|l| {
        nearest_unit((rest[l.knee] - rest[l.hip]).norm() + (rest[l.ankle] - rest[l.knee]).norm())
    });
    if let Some(unit) = unit {
        for point in draft.points.iter_mut().flatten() {
            if let SourcePoint::Virtual { offset, .. } = point {
                *offset = offset.map(|v| v * unit);
            }
        }
    }
    MapDraft {
        points: draft.points,
        unit,
        problems: draft.problems,
        virtual_points: draft.virtual_points,
        by_structure: reading == Reading::Structure,
    }
}

/// A draft as the guess fills it in: the point found per canonical joint, what is missing, and
/// how each virtual point was made.
struct Filling<'r, 'a> {
    rig: &'r Rig<'a>,
    reading: Reading,
    points: [Vec<SourcePoint>; JOINT_COUNT],
    problems: Vec<String>,
    virtual_points: Vec<String>,
}

impl Filling<'_, '_> {
    fn set(&mut self, canonical: usize, point: SourcePoint) {
        self.points[canonical] = vec![point];
    }

    fn joint(&self, j: usize) -> SourcePoint {
        SourcePoint::Joint(self.rig.name(j))
    }

    /// The legs' and arms' points; the ankles with no toe beyond them, per side.
    fn limbs(&mut self, limbs: &Limbs) -> [Option<usize>; 2] {
        let rig = self.rig;
        let mut toeless = [None; 2];
        for s in 0..2 {
            if let Some(Leg { hip, knee, ankle }) = limbs.legs[s] {
                let [up_leg, leg, foot, toe] = joint::LEGS[s];
                self.set(foot, self.joint(ankle));
                self.set(leg, self.joint(knee));
                self.set(up_leg, self.joint(hip));
                match rig.limb_end(ankle, Reading::Names) {
                    Some(end) => self.set(toe, end),
                    None => toeless[s] = Some(ankle),
                }
            }
            if let Some(arm) = limbs.arms[s] {
                self.arm(s, arm);
            }
        }
        toeless
    }

    fn arm(&mut self, side: usize, limb: Arm) {
        let rig = self.rig;
        let [arm, fore_arm, hand, hand_end] = joint::ARMS[side];
        self.set(fore_arm, self.joint(limb.elbow));
        self.set(arm, self.joint(limb.shoulder));
        let beyond = reference_hand_over_forearm();
        match limb.wrist {
            Wrist::Joint(h) => {
                self.set(hand, self.joint(h));
                let end = rig.limb_end(h, self.reading).unwrap_or_else(|| {
                    self.virtual_points.push(format!(
                        "{}: the forearm continued {beyond:.2} of its length beyond `{}`",
                        JOINT_NAMES[hand_end],
                        rig.name(h)
                    ));
                    rig.continued(h, beyond)
                });
                self.set(hand_end, end);
            }
            Wrist::ForearmEnd => {
                let elbow = limb.elbow;
                let end_site = rig.skeleton.end_sites()[elbow].expect("a forearm End Site");
                self.set(hand, SourcePoint::EndSite(rig.name(elbow)));
                self.virtual_points.push(format!(
                    "{}: the End Site of `{}` (the rig has no hand); {}: {beyond:.2} of the \
                     forearm beyond it",
                    JOINT_NAMES[hand],
                    rig.name(elbow),
                    JOINT_NAMES[hand_end],
                ));
                self.set(
                    hand_end,
                    SourcePoint::Virtual {
                        joint: rig.name(elbow),
                        offset: (end_site * (1.0 + beyond)).into(),
                    },
                );
            }
        }
    }

    /// For `canonical`, the joint `pick` chose between `start` and `end`, else a virtual
    /// point halfway from `start` to `end`.
    fn between_or_halfway(
        &mut self,
        canonical: usize,
        start: usize,
        end: usize,
        pick: Option<usize>,
    ) {
        let rig = self.rig;
        let point = match pick {
            Some(j) => self.joint(j),
            None => {
                self.virtual_points.push(format!(
                    "{}: halfway from `{}` to `{}` (no joint between)",
                    JOINT_NAMES[canonical],
                    rig.name(start),
                    rig.name(end)
                ));
                SourcePoint::Virtual {
                    joint: rig.name(start),
                    offset: (rig.skeleton.offsets()[end] * 0.5).into(),
                }
            }
        };
        self.set(canonical, point);
    }

    /// Hips and Spine1 above the thighs and arms, Spine between them, Head and Neck above.
    fn torso(&mut self, ups: [Option<usize>; 2], shoulders: [Option<usize>; 2]) {
        let rig = self.rig;
        let hips = match ups {
            [Some(l), Some(r)] => rig.common_ancestor(l, r),
            _ => None,
        };
        let chest = match shoulders {
            [Some(l), Some(r)] => rig.common_ancestor(l, r),
            _ => None,
        };
        let (Some(hips), Some(chest)) = (hips, chest) else {
            self.problems
                .push("no common hips above both thighs, or no chest above both arms".to_string());
            return;
        };
        self.set(joint::HIPS, self.joint(hips));
        self.set(joint::SPINE1, self.joint(chest));
        let spine_path = rig.between(hips, chest);
        let spine = match self.reading {
            Reading::Names => spine_path
                .iter()
                .copied()
                .find(|&j| rig.normalized[j].contains("spine"))
                .or_else(|| spine_path.first().copied()),
            Reading::Structure => rig.at_proportion(&spine_path, chest, reference_spine_share()),
        };
        self.between_or_halfway(joint::SPINE, hips, chest, spine);
        let upper_arms: Vec<usize> = shoulders.iter().flatten().copied().collect();
        match self.head(chest, &upper_arms) {
            Some(head) => {
                self.set(joint::HEAD, self.joint(head));
                let neck_path = rig.between(chest, head);
                let neck = match self.reading {
                    Reading::Names => neck_path
                        .iter()
                        .rev()
                        .copied()
                        .find(|&j| rig.normalized[j].contains("neck"))
                        .or_else(|| neck_path.last().copied()),
                    Reading::Structure => {
                        rig.at_proportion(&neck_path, head, reference_neck_share())
                    }
                };
                self.between_or_halfway(joint::NECK, chest, head, neck);
            }
            None => self
                .problems
                .push(format!("no head below `{}`", rig.name(chest))),
        }
    }

    fn head(&self, chest: usize, upper_arms: &[usize]) -> Option<usize> {
        let (rig, skeleton) = (self.rig, self.rig.skeleton);
        if self.reading == Reading::Structure {
            return structure::head(skeleton, chest, upper_arms);
        }
        let above_chest = |j: usize| {
            skeleton.ancestors(j).skip(1).any(|a| a == chest)
                && side(&skeleton.names()[j]).is_none()
        };
        // On an arm's path: above an upper arm (a clavicle) or in the arm (an unsided finger).
        let on_an_arm = |j: usize| {
            upper_arms.iter().any(|&a| {
                skeleton.ancestors(a).any(|x| x == j) || skeleton.ancestors(j).any(|x| x == a)
            })
        };
        (chest + 1..skeleton.len())
            .find(|&j| rig.normalized[j].contains("head") && above_chest(j))
            // Not named (a metarig's `spine.006`): the deepest unsided joint above the chest,
            // off the arms' paths: the end of the neck and head chain.
            .or_else(|| {
                (chest + 1..skeleton.len())
                    .filter(|&j| above_chest(j) && !on_an_arm(j) && rig.has_length(j))
                    .max_by_key(|&j| (skeleton.ancestors(j).count(), std::cmp::Reverse(j)))
            })
    }

    /// No toe (an ankle that ends the leg): a point ahead of the ankle, level with it, at the
    /// reference's foot-to-shin proportion, as the canonical T-pose has it. Ahead is the rest
    /// pose's left (thigh to thigh) crossed with its up (ankle to knee). With no way ahead (a
    /// rig with no width: refused later as no body), the shin continued.
    fn virtual_toes(&mut self, legs: &[Option<Leg>; 2], toeless: [Option<usize>; 2]) {
        let (rig, skeleton) = (self.rig, self.rig.skeleton);
        let rest = skeleton.rest_positions();
        let ahead = match legs {
            [Some(left), Some(right)] => {
                let up: Vector3<f64> = [left, right]
                    .iter()
                    .map(|l| rest[l.knee] - rest[l.ankle])
                    .sum();
                Some((rest[left.hip] - rest[right.hip]).cross(&up))
                    .filter(|a| a.norm() > 1e-9)
                    .map(|a| a.normalize())
            }
            _ => None,
        };
        for (s, ankle) in toeless.iter().enumerate() {
            let Some(f) = *ankle else { continue };
            let toe = joint::LEGS[s][3];
            let point = match ahead {
                Some(ahead) => {
                    let shin = skeleton.offsets()[f].norm();
                    self.virtual_points.push(format!(
                        "{}: ahead of `{}` by {:.2} of its shin (the rig has no toe)",
                        JOINT_NAMES[toe],
                        rig.name(f),
                        reference_foot_over_shin()
                    ));
                    SourcePoint::Virtual {
                        joint: rig.name(f),
                        offset: (ahead * shin * reference_foot_over_shin()).into(),
                    }
                }
                None => rig.continued(f, 0.3),
            };
            self.set(toe, point);
        }
    }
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
            "CC_Base_L_Thigh",
            "thigh.L.001",
            "lThigh",
            "LUArm",
            "thigh_l",
            "KneeLeft",
        ] {
            assert_eq!(side(name), Some(Side::Left), "{name}");
        }
        for name in [
            "RightArm",
            "Foot_R",
            "r_foot",
            "RThumb",
            "foot.R",
            "CC_Base_R_Calf",
            "rShin",
        ] {
            assert_eq!(side(name), Some(Side::Right), "{name}");
        }
        for name in [
            "Hips",
            "Spine1",
            "LowerBack",
            "Neck",
            "Head",
            "L5",
            "lowerarm",
            "Ab",
            "CC_Base_Hip",
        ] {
            assert_eq!(side(name), None, "{name}");
        }
    }
}
