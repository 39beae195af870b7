//! Step 2 of the paper's data processing, and the retargeting baseline of its Figure 3: a
//! normalized motion on a body with other bone lengths.

use mocap_ik::{Damping, IkConfig, IkReport, IkSolver, Target, fitting_ik};
use mocap_skeleton::nalgebra::Vector3;
use mocap_skeleton::{
    Body, BoneGroup, CONTACT_JOINTS, JOINT_COUNT, JointMap, Motion, Positions, Ratios,
    SKELETON_INDEX, body_positions, foot_contacts, joint,
};

use crate::DatasetError;
use crate::normalize::{Normalized, normalize};

/// Frames over which a planted foot blends back into the copied motion before and after each
/// contact, so that lifting a foot does not pop.
pub const CONTACT_BLEND_FRAMES: usize = 10;

/// The IK that plants feet: legs only, 1e-3 cm. Its damping never falls below 0.5 (cm per
/// radian): planting holds points only horizontally, and an undamped step along the freedom
/// left would swing a leg through a straight knee.
pub fn leg_ik() -> IkConfig {
    IkConfig {
        damping: Damping::Adaptive {
            initial: 1.0,
            min: 0.5,
            max: 1e8,
        },
        max_iterations: 30,
        tolerance: 1e-3,
        move_root: false,
    }
}

/// A motion on a body of other proportions.
#[derive(Clone, Debug)]
pub struct Augmented {
    /// The target body.
    pub body: Body,
    /// The ratios it was made with.
    pub ratios: Ratios,
    /// The motion of the body's skeleton ([`Body::skeleton`]), 60 fps.
    pub motion: Motion,
    /// Its canonical joint positions per frame (cm).
    pub positions: Vec<Positions>,
    /// The leg IK report of each frame that needed it (frame, report).
    pub leg_reports: Vec<(usize, IkReport)>,
}

/// Start and end (exclusive) of each run of `true`.
fn runs(flags: impl Iterator<Item = bool>) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    let mut length = 0;
    for (t, on) in flags.enumerate() {
        match (on, start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                out.push((s, t));
                start = None;
            }
            _ => {}
        }
        length = t + 1;
    }
    if let Some(s) = start {
        out.push((s, length));
    }
    out
}

/// Where each contact point is planted and how strongly, per frame: while in contact, where
/// the run holds it ([`held_positions`]) with weight 1 (only the horizontal part is used: see
/// [`frame_targets`]); over [`CONTACT_BLEND_FRAMES`]
/// around the run, falling linearly to 0, so that lifting a foot does not pop.
fn plants(positions: &[Positions], contacts: &[[bool; 4]]) -> Vec<[(f64, Vector3<f64>); 4]> {
    let n = positions.len();
    let mut out = vec![[(0.0, Vector3::zeros()); 4]; n];
    for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
        for (start, end) in runs(contacts.iter().map(|c| c[k])) {
            // Frames of the run where the other point of the same foot touches too.
            let partner = k ^ 1;
            let flat: Vec<bool> = contacts[start..end].iter().map(|c| c[partner]).collect();
            let held = held_positions(&positions[start..end], j, &flat);
            let lo = start.saturating_sub(CONTACT_BLEND_FRAMES);
            let hi = (end + CONTACT_BLEND_FRAMES).min(n);
            for (t, slot) in out.iter_mut().enumerate().take(hi).skip(lo) {
                let (distance, at) = if t < start {
                    (start - t, held[0])
                } else if t >= end {
                    (t + 1 - end, held[end - start - 1])
                } else {
                    (0, held[t - start])
                };
                let mut weight = 1.0 - distance as f64 / (CONTACT_BLEND_FRAMES + 1) as f64;
                // A blend pulls less the further the point is from where it will be held,
                // and not at all past BLEND_REACH_CM: a swinging foot is not yanked down
                // early, and a clip that cuts to another pose does not drag a foot across the
                // cut. Fading with the distance keeps the pull continuous.
                if distance > 0 {
                    let free = positions[t][j];
                    let apart = (free.x - at.x).hypot(free.z - at.z);
                    weight *= (1.0 - apart / BLEND_REACH_CM).max(0.0);
                }
                // The nearest run wins where two blends overlap.
                if weight > slot[k].0 {
                    slot[k] = (weight, at);
                }
            }
        }
    }
    out
}

/// How far (cm, horizontally) a blend may pull a point towards where a contact holds it.
const BLEND_REACH_CM: f64 = 20.0;

/// A contact point that drifts further than this (cm, horizontally) within one run is planted
/// anew: Holden's rule calls a foot in contact while it creeps up to 1.26 cm a frame, and over
/// a long run (a turn on the spot) one fixed point would be out of the leg's reach.
pub const REPLANT_DISTANCE_CM: f64 = 20.0;

/// Where one run of contact holds point `joint`, frame by frame: the mean of each stretch
/// that stays within [`REPLANT_DISTANCE_CM`] of its start, with the steps between stretches
/// spread over [`CONTACT_BLEND_FRAMES`] frames each way (a moving average within the run).
fn held_positions(run: &[Positions], joint: usize, flat: &[bool]) -> Vec<Vector3<f64>> {
    let mut stretches: Vec<(usize, usize)> = Vec::new();
    let mut start = 0;
    for t in 0..run.len() {
        let (a, b) = (run[start][joint], run[t][joint]);
        if (a.x - b.x).hypot(a.z - b.z) > REPLANT_DISTANCE_CM {
            stretches.push((start, t));
            start = t;
        }
    }
    stretches.push((start, run.len()));
    // Each stretch holds the point where the pose of one frame has it: the middle frame of
    // the longest flat-foot phase (heel and toe both touching) in the stretch, else the
    // stretch's middle. Heel and toe held through the same flat phase are then exactly a foot
    // apart, as in that frame's pose; the means of their separate runs were not, and the foot
    // pitched to make up the difference. The middle keeps the held point nearest the copied
    // one over the stretch.
    let mut raw = Vec::with_capacity(run.len());
    for &(a, b) in &stretches {
        let reference = runs(flat[a..b].iter().copied())
            .into_iter()
            .max_by_key(|(s, e)| (e - s, usize::MAX - s))
            .map_or((a + b) / 2, |(s, e)| a + (s + e) / 2);
        raw.extend(std::iter::repeat_n(run[reference][joint], b - a));
    }
    let b = CONTACT_BLEND_FRAMES;
    (0..raw.len())
        .map(|t| {
            let window = &raw[t.saturating_sub(b)..(t + b + 1).min(raw.len())];
            window.iter().sum::<Vector3<f64>>() / window.len() as f64
        })
        .collect()
}

/// The leg IK targets of one frame: each planted point held horizontally where it is planted
/// (blended with where the copied motion has it), free to roll up and down, and every point
/// under the floor lifted to it. Returns whether any point must move.
fn frame_targets(
    free: &[Vector3<f64>; 4],
    plants: &[(f64, Vector3<f64>); 4],
    list: &mut Vec<Target>,
) -> bool {
    list.clear();
    let mut moves = false;
    for k in 0..4 {
        let joint = SKELETON_INDEX[CONTACT_JOINTS[k]];
        let (w, planted) = plants[k];
        if w > 0.0 {
            let goal = free[k].lerp(&planted, w);
            moves |= (goal.x - free[k].x).hypot(goal.z - free[k].z) > 1e-9;
            list.push(Target::joint(joint, goal, 1.0).on_axes(true, false, true));
        }
        if free[k].y < 0.0 {
            moves = true;
            list.push(floor_target(joint, free[k]));
        }
    }
    moves
}

/// Holds a point at the floor's height, wherever it is horizontally.
fn floor_target(joint: usize, at: Vector3<f64>) -> Target {
    Target::joint(joint, Vector3::new(at.x, 0.0, at.z), 1.0).on_axes(false, true, false)
}

/// The normalized motion copied onto the reference body scaled by `ratios`, before any IK:
/// local rotations as they are, the root's horizontal travel scaled by the leg ratio (the mean
/// of the two) and its height by the ratio of T-pose hip heights. This plain scaled copy is
/// what [`augment`] starts from, and what its feet are measured against.
pub fn copy_to_body(normalized: &Motion, reference: &Body, ratios: &Ratios) -> (Body, Motion) {
    let body = reference.scaled(ratios);
    let skeleton = body.skeleton();
    assert_eq!(
        normalized.skeleton().len(),
        skeleton.len(),
        "the normalized motion must be of a body's skeleton"
    );
    let legs = 0.5 * (ratios[BoneGroup::LeftLeg as usize] + ratios[BoneGroup::RightLeg as usize]);
    // Horizontal travel scales with the legs (SPEC.md). The height scales with the hips'
    // height in the T-pose, which also counts the hip links the spine ratio scales: by the
    // leg ratio alone, long legs under a short spine stood their feet 10 cm over the floor.
    let height = body.hip_height() / reference.hip_height();
    let frames = normalized.frame_count();
    let mut translations = Vec::with_capacity(frames * skeleton.len());
    let mut rotations = Vec::with_capacity(frames * skeleton.len());
    for f in 0..frames {
        let mut t = skeleton.offsets().to_vec();
        let root = normalized.translations(f)[0];
        t[0] = Vector3::new(root.x * legs, root.y * height, root.z * legs);
        translations.extend(t);
        rotations.extend_from_slice(normalized.rotations(f));
    }
    let motion = Motion::new(skeleton, normalized.fps(), translations, rotations);
    (body, motion)
}

/// The normalized motion on the reference body scaled by `ratios` (the paper's augmentation,
/// and the baseline retargeter): local rotations copied, the root's horizontal travel scaled
/// by the leg ratio (the mean of the two) and its height by the ratio of T-pose hip heights,
/// then leg IK so that heels and toes in contact (`contacts`, of the normalized motion) stay
/// planted and none goes under the floor ([`plant_feet`]).
pub fn augment(
    normalized: &Motion,
    contacts: &[[bool; 4]],
    reference: &Body,
    ratios: &Ratios,
    ik: IkConfig,
) -> Augmented {
    let (body, motion) = copy_to_body(normalized, reference, ratios);
    plant_feet(body, ratios, motion, contacts, ik)
}

/// Leg IK on a motion of `body`'s skeleton: each heel and toe the source has in contact is
/// held horizontally where this motion puts it during the contact (see `plants`), and none
/// goes under the floor. Only the legs move (UpLeg, Leg, Foot); frames that need nothing are
/// left as they are.
pub fn plant_feet(
    body: Body,
    ratios: &Ratios,
    mut motion: Motion,
    contacts: &[[bool; 4]],
    ik: IkConfig,
) -> Augmented {
    let skeleton = motion.skeleton().clone();
    let frames = motion.frame_count();
    let copied = body_positions(&motion);
    let plants = plants(&copied, contacts);

    let movable: Vec<usize> = [
        joint::LEFT_UP_LEG,
        joint::LEFT_LEG,
        joint::LEFT_FOOT,
        joint::RIGHT_UP_LEG,
        joint::RIGHT_LEG,
        joint::RIGHT_FOOT,
    ]
    .map(|j| SKELETON_INDEX[j])
    .to_vec();
    let mut solver = IkSolver::new(&skeleton, ik).with_movable_joints(&movable);
    let mut leg_reports = Vec::new();
    let mut list = Vec::with_capacity(8);
    for f in 0..frames {
        let free = CONTACT_JOINTS.map(|j| copied[f][j]);
        if !frame_targets(&free, &plants[f], &mut list) {
            continue;
        }
        let mut t = motion.translations(f).to_vec();
        let mut r = motion.rotations(f).to_vec();
        let mut report = solver.solve(&mut t, &mut r, &list);
        // Planting one point can swing another under the floor: lift those and solve again
        // (a lifted point can lower another, so a few rounds).
        for _ in 0..3 {
            let (after, _) = skeleton.forward_kinematics(&t, &r);
            let mut lifted = false;
            for &j in &CONTACT_JOINTS {
                let joint = SKELETON_INDEX[j];
                if after[joint].y < -1e-6 {
                    // The floor replaces whatever held the point's height.
                    list.retain(|t| !(t.joint == joint && t.axes.y > 0.0));
                    list.push(floor_target(joint, after[joint]));
                    lifted = true;
                }
            }
            if !lifted {
                break;
            }
            report = solver.solve(&mut t, &mut r, &list);
        }
        motion.rotations_mut(f).copy_from_slice(&r);
        leg_reports.push((f, report));
    }
    let positions = body_positions(&motion);
    Augmented {
        body,
        ratios: *ratios,
        motion,
        positions,
        leg_reports,
    }
}

/// Everything the baseline retargeter computed for one clip.
#[derive(Clone, Debug)]
pub struct Baseline {
    /// The clip on the reference body.
    pub normalized: Normalized,
    /// Foot contacts of the normalized clip, per frame.
    pub contacts: Vec<[bool; 4]>,
    /// The clip on the target body.
    pub retargeted: Augmented,
}

/// The IK baseline retargeter: a motion of any rig (in cm, as read with the map's unit), its
/// joint map, and five bone ratios (right arm, left arm, right leg, left leg, spine) relative
/// to the reference body. The result is a 60 fps motion of `Body::reference().scaled(ratios)`.
pub fn retarget_baseline(
    source: &Motion,
    map: &JointMap,
    ratios: &Ratios,
) -> Result<Baseline, DatasetError> {
    if let Some(bad) = ratios.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(DatasetError::BadRatio(*bad));
    }
    let resolved = map.resolve(source.skeleton()).map_err(DatasetError::Map)?;
    let positions = resolved.motion_positions(&source.resample(60.0));
    let reference = Body::reference();
    let normalized = normalize(&positions, &reference, &[1.0; JOINT_COUNT], fitting_ik())?;
    let contacts = foot_contacts(&normalized.positions);
    let retargeted = augment(&normalized.motion, &contacts, &reference, ratios, leg_ik());
    Ok(Baseline {
        normalized,
        contacts,
        retargeted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_of_flags() {
        let flags = [true, true, false, true, false, false, true];
        assert_eq!(runs(flags.into_iter()), vec![(0, 2), (3, 4), (6, 7)]);
        assert_eq!(runs([false; 3].into_iter()), vec![]);
    }
}
