//! Step 2 of the paper's data processing, and the retargeting baseline of its Figure 3: a
//! normalized motion on a body with other bone lengths.

use mocap_ik::{IkConfig, fitting_ik};
use mocap_skeleton::nalgebra::Vector3;
use mocap_skeleton::{Body, BoneGroup, JointMap, Motion, Positions, Ratios, foot_contacts};

use crate::DatasetError;
use crate::normalize::{Grounding, NORMALIZE_WEIGHTS, Normalized, normalize, normalize_on};
use crate::plant::{Augmented, leg_ik, plant_feet};

/// The normalized motion copied onto the reference body scaled by `ratios`, before any IK:
/// local rotations as they are, the root's horizontal travel scaled by the leg ratio (the mean
/// of the two) and its height by the ratio of T-pose hip heights. This plain scaled copy is
/// what [`augment`] starts from, and what its feet are measured against.
pub fn copy_to_body(normalized: &Motion, reference: &Body, ratios: &Ratios) -> (Body, Motion) {
    let body = reference.scaled(ratios);
    let motion = copy_onto(normalized, reference, &body);
    (body, motion)
}

/// [`copy_to_body`] for any body: one measured from a rig has its own length for every bone,
/// not only its groups' (the leg ratio that scales the travel is its legs' over the
/// reference's).
pub fn copy_onto(normalized: &Motion, reference: &Body, body: &Body) -> Motion {
    let skeleton = body.skeleton();
    assert_eq!(
        normalized.skeleton().len(),
        skeleton.len(),
        "the normalized motion must be of a body's skeleton"
    );
    let ratios = body.ratios_to(reference);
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
    Motion::new(skeleton, normalized.fps(), translations, rotations)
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
    augment_onto(
        normalized,
        contacts,
        reference,
        reference.scaled(ratios),
        ik,
    )
}

/// [`augment`] onto any body (one measured from a rig, say), its ratios those of its groups.
pub fn augment_onto(
    normalized: &Motion,
    contacts: &[[bool; 4]],
    reference: &Body,
    body: Body,
    ik: IkConfig,
) -> Augmented {
    let motion = copy_onto(normalized, reference, &body);
    let ratios = body.ratios_to(reference);
    plant_feet(body, &ratios, motion, contacts, ik)
}

/// Everything the baseline retargeter computed for one clip.
#[derive(Clone, Debug)]
pub struct Baseline {
    /// The source's canonical joint positions at 60 fps (cm) that were normalized: what a
    /// filter of the source starts from (the filtered guide of `retarget --model`).
    pub source: Vec<Positions>,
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
    retarget_baseline_onto(source, map, &Body::reference().scaled(ratios))
}

/// [`retarget_baseline`] onto any body, such as one measured from a rig ([`Body::measure`]),
/// so that every canonical bone has the rig's own length.
pub fn retarget_baseline_onto(
    source: &Motion,
    map: &JointMap,
    body: &Body,
) -> Result<Baseline, DatasetError> {
    let resolved = map.resolve(source.skeleton()).map_err(DatasetError::Map)?;
    let positions = resolved.motion_positions(&source.resample(60.0));
    retarget_positions_onto(&positions, body)
}

/// [`retarget_baseline_onto`] from the source's canonical joint positions at 60 fps (cm): for
/// a source corrupted or filtered as positions (`eval --jitter`).
pub fn retarget_positions_onto(
    positions: &[Positions],
    body: &Body,
) -> Result<Baseline, DatasetError> {
    retarget_grounded(positions, None, body)
}

/// [`retarget_positions_onto`] with the source's floor and scale given ([`normalize_on`]): for
/// a clip cleaned of capture noise (low-passed, denoised), put on the reference body as the
/// noisy clip it came from was ([`Normalized::grounding`]).
pub fn retarget_cleaned_onto(
    positions: &[Positions],
    grounding: Grounding,
    body: &Body,
) -> Result<Baseline, DatasetError> {
    retarget_grounded(positions, Some(grounding), body)
}

fn retarget_grounded(
    positions: &[Positions],
    grounding: Option<Grounding>,
    body: &Body,
) -> Result<Baseline, DatasetError> {
    if let Some((child, &length)) =
        (body.lengths().iter().enumerate().skip(1)).find(|(_, l)| !(l.is_finite() && **l > 0.0))
    {
        let joint = mocap_skeleton::JOINT_NAMES[child];
        return Err(DatasetError::BadBone { joint, length });
    }
    let reference = Body::reference();
    let normalized = match grounding {
        Some(grounding) => normalize_on(
            positions,
            grounding,
            &reference,
            &NORMALIZE_WEIGHTS,
            fitting_ik(),
        )?,
        None => normalize(positions, &reference, &NORMALIZE_WEIGHTS, fitting_ik())?,
    };
    let contacts = foot_contacts(&normalized.positions);
    let retargeted = augment_onto(
        &normalized.motion,
        &contacts,
        &reference,
        body.clone(),
        leg_ik(),
    );
    Ok(Baseline {
        source: positions.to_vec(),
        normalized,
        contacts,
        retargeted,
    })
}
