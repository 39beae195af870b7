//! Humanoid rigs from outside `../shared/data`, written here in each common vocabulary, with
//! their joints in shuffled order, extra helpers (twist bones), in cm and in metres, and with
//! joints missing (no hands, no neck, one spine joint): the guessed map must place every
//! canonical joint where the rig has it, and a rig with no body is refused.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_io::Bvh;
use mocap_skeleton::nalgebra::Vector3;
use mocap_skeleton::{JOINT_COUNT, JOINT_NAMES, MappedClip, SkeletonError, joint};

/// The parts of a humanoid, as the template below builds it.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Role {
    Hips,
    SpineA,
    SpineB,
    Chest,
    Neck,
    Head,
    Clavicle(Side),
    UpperArm(Side),
    UpperArmTwist(Side),
    ForeArm(Side),
    Hand(Side),
    Finger(Side),
    Thigh(Side),
    ThighTwist(Side),
    Shin(Side),
    Foot(Side),
    Toe(Side),
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Side {
    L,
    R,
}

use Role::*;

/// A part of the template: its role, its parent, its offset and, where it ends a chain, its
/// End Site.
type Part = (Role, Option<Role>, [f64; 3], Option<[f64; 3]>);

/// The template: each part, its parent and its offset (cm; Y up, facing +Z, left +X), and the
/// End Site of the parts that end a chain.
fn template() -> Vec<Part> {
    let mut parts = vec![
        (Hips, None, [0.0, 95.0, 0.0], None),
        (SpineA, Some(Hips), [0.0, 9.0, -1.0], None),
        (SpineB, Some(SpineA), [0.0, 10.0, 0.0], None),
        (Chest, Some(SpineB), [0.0, 11.0, 1.0], None),
        (Neck, Some(Chest), [0.0, 14.0, 0.0], None),
        (Head, Some(Neck), [0.0, 9.0, 1.0], Some([0.0, 16.0, 0.0])),
    ];
    for (side, x) in [(Side::L, 1.0), (Side::R, -1.0)] {
        parts.extend([
            (Clavicle(side), Some(Chest), [3.0 * x, 11.0, 0.0], None),
            (
                UpperArm(side),
                Some(Clavicle(side)),
                [14.0 * x, 0.0, 0.0],
                None,
            ),
            (
                UpperArmTwist(side),
                Some(UpperArm(side)),
                [12.0 * x, 0.0, 0.0],
                Some([5.0 * x, 0.0, 0.0]),
            ),
            (
                ForeArm(side),
                Some(UpperArm(side)),
                [28.0 * x, 0.0, 0.0],
                None,
            ),
            (Hand(side), Some(ForeArm(side)), [24.0 * x, 0.0, 0.0], None),
            (
                Finger(side),
                Some(Hand(side)),
                [9.0 * x, 0.0, 0.5],
                Some([4.0 * x, 0.0, 0.0]),
            ),
            (Thigh(side), Some(Hips), [9.0 * x, -6.0, 0.0], None),
            (
                ThighTwist(side),
                Some(Thigh(side)),
                [0.0, -20.0, 0.0],
                Some([0.0, -5.0, 0.0]),
            ),
            (Shin(side), Some(Thigh(side)), [0.0, -42.0, 1.0], None),
            (Foot(side), Some(Shin(side)), [0.0, -41.0, -1.0], None),
            (
                Toe(side),
                Some(Foot(side)),
                [0.0, -6.0, 13.0],
                Some([0.0, 0.0, 4.0]),
            ),
        ]);
    }
    parts
}

/// A vocabulary: a part's joint name, or `None` where such rigs have no joint for it.
type Names = fn(Role) -> Option<String>;

fn sided(side: Side, left: &str, right: &str) -> String {
    match side {
        Side::L => left.to_string(),
        Side::R => right.to_string(),
    }
}

fn mixamo(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("mixamorig:{}{part}", sided(side, "Left", "Right"));
    Some(match role {
        Hips => "mixamorig:Hips".into(),
        SpineA => "mixamorig:Spine".into(),
        SpineB => "mixamorig:Spine1".into(),
        Chest => "mixamorig:Spine2".into(),
        Neck => "mixamorig:Neck".into(),
        Head => "mixamorig:Head".into(),
        Clavicle(x) => s(x, "Shoulder"),
        UpperArm(x) => s(x, "Arm"),
        UpperArmTwist(_) | ThighTwist(_) => return None,
        ForeArm(x) => s(x, "ForeArm"),
        Hand(x) => s(x, "Hand"),
        Finger(x) => s(x, "HandMiddle1"),
        Thigh(x) => s(x, "UpLeg"),
        Shin(x) => s(x, "Leg"),
        Foot(x) => s(x, "Foot"),
        Toe(x) => s(x, "ToeBase"),
    })
}

fn unreal(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("{part}_{}", sided(side, "l", "r"));
    Some(match role {
        Hips => "pelvis".into(),
        SpineA => "spine_01".into(),
        SpineB => "spine_02".into(),
        Chest => "spine_03".into(),
        Neck => "neck_01".into(),
        Head => "head".into(),
        Clavicle(x) => s(x, "clavicle"),
        UpperArm(x) => s(x, "upperarm"),
        UpperArmTwist(x) => format!("upperarm_twist_01_{}", sided(x, "l", "r")),
        ForeArm(x) => s(x, "lowerarm"),
        Hand(x) => s(x, "hand"),
        Finger(x) => format!("middle_01_{}", sided(x, "l", "r")),
        Thigh(x) => s(x, "thigh"),
        ThighTwist(x) => format!("thigh_twist_01_{}", sided(x, "l", "r")),
        Shin(x) => s(x, "calf"),
        Foot(x) => s(x, "foot"),
        Toe(x) => s(x, "ball"),
    })
}

fn character_creator(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("CC_Base_{}_{part}", sided(side, "L", "R"));
    Some(match role {
        Hips => "CC_Base_Hip".into(),
        SpineA => "CC_Base_Waist".into(),
        SpineB => "CC_Base_Spine01".into(),
        Chest => "CC_Base_Spine02".into(),
        Neck => "CC_Base_NeckTwist01".into(),
        Head => "CC_Base_Head".into(),
        Clavicle(x) => s(x, "Clavicle"),
        UpperArm(x) => s(x, "Upperarm"),
        UpperArmTwist(x) => s(x, "UpperarmTwist01"),
        ForeArm(x) => s(x, "Forearm"),
        Hand(x) => s(x, "Hand"),
        Finger(x) => s(x, "Mid1"),
        Thigh(x) => s(x, "Thigh"),
        ThighTwist(x) => s(x, "ThighTwist01"),
        Shin(x) => s(x, "Calf"),
        Foot(x) => s(x, "Foot"),
        Toe(x) => s(x, "ToeBase"),
    })
}

/// Blender's metarig (Rigify's source): the spine is one chain of `spine.NNN` bones.
fn metarig(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("{part}.{}", sided(side, "L", "R"));
    Some(match role {
        Hips => "spine".into(),
        SpineA => "spine.001".into(),
        SpineB => "spine.002".into(),
        Chest => "spine.003".into(),
        Neck => "spine.004".into(),
        Head => "spine.005".into(),
        Clavicle(x) => s(x, "shoulder"),
        UpperArm(x) => s(x, "upper_arm"),
        UpperArmTwist(_) | ThighTwist(_) => return None,
        ForeArm(x) => s(x, "forearm"),
        Hand(x) => s(x, "hand"),
        Finger(x) => s(x, "f_middle.01"),
        Thigh(x) => s(x, "thigh"),
        Shin(x) => s(x, "shin"),
        Foot(x) => s(x, "foot"),
        Toe(x) => s(x, "toe"),
    })
}

fn optitrack(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("{}{part}", sided(side, "L", "R"));
    Some(match role {
        Hips => "Hips".into(),
        SpineA => "Ab".into(),
        SpineB => return None,
        Chest => "Chest".into(),
        Neck => "Neck".into(),
        Head => "Head".into(),
        Clavicle(x) => s(x, "Shoulder"),
        UpperArm(x) => s(x, "UArm"),
        UpperArmTwist(_) | ThighTwist(_) => return None,
        ForeArm(x) => s(x, "FArm"),
        Hand(x) => s(x, "Hand"),
        Finger(x) => s(x, "HandMiddle1"),
        Thigh(x) => s(x, "Thigh"),
        Shin(x) => s(x, "Shin"),
        Foot(x) => s(x, "Foot"),
        Toe(x) => s(x, "Toe"),
    })
}

/// Rokoko Smartsuit: Thigh, Shin, four spine joints, fingers numbered from the thumb.
fn rokoko(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("{}{part}", sided(side, "Left", "Right"));
    Some(match role {
        Hips => "Hips".into(),
        SpineA => "Spine1".into(),
        SpineB => "Spine2".into(),
        Chest => "Spine4".into(),
        Neck => "Neck".into(),
        Head => "Head".into(),
        Clavicle(x) => s(x, "Shoulder"),
        UpperArm(x) => s(x, "Arm"),
        UpperArmTwist(_) | ThighTwist(_) => return None,
        ForeArm(x) => s(x, "ForeArm"),
        Hand(x) => s(x, "Hand"),
        Finger(x) => s(x, "Finger3Metacarpal"),
        Thigh(x) => s(x, "Thigh"),
        Shin(x) => s(x, "Shin"),
        Foot(x) => s(x, "Foot"),
        Toe(x) => s(x, "Toe"),
    })
}

/// Perception Neuron: MotionBuilder-like names, the feet ending in End Sites (no toe joint).
fn perception_neuron(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("{}{part}", sided(side, "Left", "Right"));
    Some(match role {
        Hips => "Hips".into(),
        SpineA => "Spine".into(),
        SpineB => "Spine1".into(),
        Chest => "Spine2".into(),
        Neck => "Neck".into(),
        Head => "Head".into(),
        Clavicle(x) => s(x, "Shoulder"),
        UpperArm(x) => s(x, "Arm"),
        UpperArmTwist(_) | ThighTwist(_) | Toe(_) => return None,
        ForeArm(x) => s(x, "ForeArm"),
        Hand(x) => s(x, "Hand"),
        Finger(x) => s(x, "HandMiddle1"),
        Thigh(x) => s(x, "UpLeg"),
        Shin(x) => s(x, "Leg"),
        Foot(x) => s(x, "Foot"),
    })
}

fn xsens(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("{}{part}", sided(side, "Left", "Right"));
    Some(match role {
        Hips => "Pelvis".into(),
        SpineA => "L5".into(),
        SpineB => "L3".into(),
        Chest => "T8".into(),
        Neck => "Neck".into(),
        Head => "Head".into(),
        Clavicle(x) => s(x, "Shoulder"),
        UpperArm(x) => s(x, "UpperArm"),
        UpperArmTwist(_) | ThighTwist(_) | Finger(_) => return None,
        ForeArm(x) => s(x, "ForeArm"),
        Hand(x) => s(x, "Hand"),
        Thigh(x) => s(x, "UpperLeg"),
        Shin(x) => s(x, "LowerLeg"),
        Foot(x) => s(x, "Foot"),
        Toe(x) => s(x, "Toe"),
    })
}

fn daz(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("{}{part}", sided(side, "l", "r"));
    Some(match role {
        Hips => "hip".into(),
        SpineA => "abdomen".into(),
        SpineB => "abdomen2".into(),
        Chest => "chest".into(),
        Neck => "neck".into(),
        Head => "head".into(),
        Clavicle(x) => s(x, "Collar"),
        UpperArm(x) => s(x, "Shldr"),
        UpperArmTwist(_) | ThighTwist(_) => return None,
        ForeArm(x) => s(x, "ForeArm"),
        Hand(x) => s(x, "Hand"),
        Finger(x) => s(x, "Mid1"),
        Thigh(x) => s(x, "Thigh"),
        Shin(x) => s(x, "Shin"),
        Foot(x) => s(x, "Foot"),
        Toe(x) => s(x, "Toe"),
    })
}

/// Kinect v1: no clavicles and no neck; the wrist and the hand are both joints.
fn kinect(role: Role) -> Option<String> {
    let s = |side, part: &str| format!("{part}{}", sided(side, "Left", "Right"));
    Some(match role {
        Hips => "HipCenter".into(),
        SpineA => "Spine".into(),
        Chest => "ShoulderCenter".into(),
        Head => "Head".into(),
        UpperArm(x) => s(x, "Shoulder"),
        ForeArm(x) => s(x, "Elbow"),
        Hand(x) => s(x, "Wrist"),
        Finger(x) => s(x, "Hand"),
        Thigh(x) => s(x, "Hip"),
        Shin(x) => s(x, "Knee"),
        Foot(x) => s(x, "Ankle"),
        Toe(x) => s(x, "Foot"),
        SpineB | Neck | Clavicle(_) | UpperArmTwist(_) | ThighTwist(_) => return None,
    })
}

/// A game rig with one spine joint and no neck (23 joints).
fn one_spine_no_neck(role: Role) -> Option<String> {
    match role {
        SpineA | SpineB | Neck => None,
        Chest => Some("Spine".into()),
        other => mixamo(other).map(|n| n.trim_start_matches("mixamorig:").to_string()),
    }
}

/// Metarig without hands (a rig cut at the wrists): the forearms end in End Sites.
fn metarig_no_hands(role: Role) -> Option<String> {
    match role {
        Hand(_) | Finger(_) => None,
        other => metarig(other),
    }
}

/// A rig written from the template: BVH text with one frame of its rest pose, `scale` file
/// units per cm, children in an order shuffled by `seed`; and each part's world position (cm).
fn write_rig(names: Names, scale: f64, seed: u64) -> (String, Vec<(Role, Vector3<f64>)>) {
    let parts = template();
    let present = |role: Role| names(role).is_some();
    // A part whose parent the vocabulary lacks hangs from the nearest present ancestor.
    let mut world: Vec<(Role, Vector3<f64>)> = Vec::new();
    let position = |world: &[(Role, Vector3<f64>)], role: Role| {
        world.iter().find(|(r, _)| *r == role).map(|(_, p)| *p)
    };
    for (role, parent, offset, _) in &parts {
        let base = parent.and_then(|p| position(&world, p)).unwrap_or_default();
        world.push((*role, base + Vector3::from(*offset)));
    }
    let present_parent = |role: Role| {
        let mut up = parts.iter().find(|p| p.0 == role).unwrap().1;
        while let Some(p) = up {
            if present(p) {
                return Some(p);
            }
            up = parts.iter().find(|q| q.0 == p).unwrap().1;
        }
        None
    };
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut shuffled = |mut v: Vec<Role>| {
        for i in (1..v.len()).rev() {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            v.swap(i, (state % (i as u64 + 1)) as usize);
        }
        v
    };
    let at = |role: Role| position(&world, role).unwrap();
    let mut text = String::from("HIERARCHY\n");
    let mut channels = 0;
    // Depth-first, by an explicit stack of (role, depth, closing?).
    let mut stack = vec![(Hips, 0usize, false)];
    while let Some((role, depth, closing)) = stack.pop() {
        let pad = "  ".repeat(depth);
        if closing {
            text.push_str(&format!("{pad}}}\n"));
            continue;
        }
        let name = names(role).unwrap();
        let offset = match present_parent(role) {
            Some(parent) => (at(role) - at(parent)) * scale,
            None => Vector3::zeros(),
        };
        let keyword = if depth == 0 { "ROOT" } else { "JOINT" };
        text.push_str(&format!("{pad}{keyword} {name}\n{pad}{{\n"));
        text.push_str(&format!(
            "{pad}  OFFSET {} {} {}\n",
            offset.x, offset.y, offset.z
        ));
        if depth == 0 {
            text.push_str(&format!(
                "{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
            ));
            channels += 6;
        } else {
            text.push_str(&format!(
                "{pad}  CHANNELS 3 Zrotation Yrotation Xrotation\n"
            ));
            channels += 3;
        }
        let children: Vec<Role> = parts
            .iter()
            .map(|p| p.0)
            .filter(|&c| present(c) && present_parent(c) == Some(role))
            .collect();
        stack.push((role, depth, true));
        if children.is_empty() {
            // A chain's end: the template's End Site, or the missing child's offset.
            let end = parts
                .iter()
                .find(|p| p.0 == role)
                .unwrap()
                .3
                .map(Vector3::from)
                .or_else(|| {
                    parts
                        .iter()
                        .find(|p| p.1 == Some(role))
                        .map(|p| Vector3::from(p.2))
                })
                .unwrap_or_else(|| Vector3::new(0.0, 1.0, 0.0))
                * scale;
            text.push_str(&format!(
                "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {} {} {}\n{pad}  }}\n",
                end.x, end.y, end.z
            ));
        }
        for child in shuffled(children).into_iter().rev() {
            stack.push((child, depth + 1, false));
        }
    }
    let hips = at(Hips) * scale;
    let mut frame = vec![hips.x, hips.y, hips.z];
    frame.resize(channels, 0.0);
    let values: Vec<String> = frame.iter().map(f64::to_string).collect();
    text.push_str(&format!(
        "MOTION\nFrames: 1\nFrame Time: 0.0333333\n{}\n",
        values.join(" ")
    ));
    (text, world)
}

/// Where each canonical joint of the template stands (cm), for a vocabulary whose canonical
/// Spine is `spine`; missing joints where the guess makes them (see `JointMap::guess`).
fn expected(
    names: Names,
    spine: Option<Role>,
    world: &[(Role, Vector3<f64>)],
) -> [Vector3<f64>; JOINT_COUNT] {
    let at = |role: Role| world.iter().find(|(r, _)| *r == role).unwrap().1;
    let mut p = [Vector3::zeros(); JOINT_COUNT];
    p[joint::HIPS] = at(Hips);
    p[joint::SPINE] = spine.map_or(0.5 * (at(Hips) + at(Chest)), at);
    p[joint::SPINE1] = at(Chest);
    p[joint::NECK] = if names(Neck).is_some() {
        at(Neck)
    } else {
        0.5 * (at(Chest) + at(Head))
    };
    p[joint::HEAD] = at(Head);
    for (s, side) in [(0, Side::L), (1, Side::R)] {
        let [up_leg, leg, foot, toe] = joint::LEGS[s];
        p[up_leg] = at(Thigh(side));
        p[leg] = at(Shin(side));
        p[foot] = at(Foot(side));
        p[toe] = at(Toe(side));
        let [arm, fore_arm, hand, hand_end] = joint::ARMS[s];
        p[arm] = at(UpperArm(side));
        p[fore_arm] = at(ForeArm(side));
        p[hand] = at(Hand(side));
        // The finger, or the hand's End Site where the finger would be; no hand: beyond the
        // wrist by the reference's hand-to-forearm proportion (both sides' mean).
        p[hand_end] = if names(Hand(side)).is_some() {
            at(Finger(side))
        } else {
            let reference = mocap_skeleton::Body::reference();
            let ratio =
                |[_, _, hand, end]: [usize; 4]| reference.length(end) / reference.length(hand);
            let hand_over_forearm = 0.5 * (ratio(joint::ARMS[0]) + ratio(joint::ARMS[1]));
            at(ForeArm(side)) + (1.0 + hand_over_forearm) * (at(Hand(side)) - at(ForeArm(side)))
        };
    }
    p
}

const VOCABULARIES: [(&str, Names, Option<Role>); 12] = [
    ("Mixamo", mixamo, Some(SpineA)),
    ("Unreal mannequin", unreal, Some(SpineA)),
    ("Character Creator", character_creator, Some(SpineB)),
    ("Blender metarig", metarig, Some(SpineA)),
    ("OptiTrack Motive", optitrack, Some(SpineA)),
    ("Xsens", xsens, Some(SpineA)),
    ("Rokoko", rokoko, Some(SpineA)),
    ("Perception Neuron", perception_neuron, Some(SpineA)),
    ("DAZ", daz, Some(SpineA)),
    ("Kinect", kinect, Some(SpineA)),
    ("one spine joint, no neck", one_spine_no_neck, None),
    ("metarig without hands", metarig_no_hands, Some(SpineA)),
];

/// The clip read with the guessed map: the unit a rig written `scale` file units per cm has,
/// and every canonical joint within 0.5 cm of `want`.
fn assert_guessed_where_the_rig_has(
    what: &str,
    bvh: &Bvh,
    scale: f64,
    want: &[Vector3<f64>; JOINT_COUNT],
) {
    let clip = MappedClip::new(bvh, None).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        (clip.unit * scale - 1.0).abs() < 1e-9,
        "{what}: unit {}",
        clip.unit
    );
    let found = clip.resolved.motion_positions(&clip.motion)[0];
    for j in 0..JOINT_COUNT {
        let off = (found[j] - want[j]).norm();
        assert!(
            off < 0.5,
            "{what}: {} is {off:.2} cm from the rig's (map: {})",
            JOINT_NAMES[j],
            clip.map.to_toml()
        );
    }
}

#[test]
fn every_vocabulary_maps_by_guess_onto_the_joints_it_has() {
    for (vocabulary, names, spine) in VOCABULARIES {
        for (seed, scale) in [(0, 1.0), (1, 1.0), (2, 0.01)] {
            let what = format!("{vocabulary} (order {seed}, {scale} units per cm)");
            let (text, world) = write_rig(names, scale, seed);
            let bvh = Bvh::parse(&text).unwrap_or_else(|e| panic!("{what}: {e}\n{text}"));
            assert_guessed_where_the_rig_has(&what, &bvh, scale, &expected(names, spine, &world));
        }
    }
}

/// With every joint renamed `bone<i>`, each vocabulary's rig is read from its structure
/// alone, to the same places as from its names; and a rig with no toes, whose rest pose then
/// does not say which way it faces, is refused with why.
#[test]
fn every_vocabulary_maps_by_structure_with_its_names_taken_away() {
    // Read by structure, Spine is the joint between hips and chest nearest the reference's
    // share of the way up, not the one a vocabulary names so.
    let reference = mocap_skeleton::Body::reference();
    let spine_share = reference.length(joint::SPINE)
        / (reference.length(joint::SPINE) + reference.length(joint::SPINE1));
    for (vocabulary, names, _) in VOCABULARIES {
        let (_, world) = write_rig(names, 1.0, 0);
        let at = |role: Role| world.iter().find(|(r, _)| *r == role).unwrap().1;
        let mut below = at(Hips);
        let mut along = 0.0;
        let mut between = Vec::new();
        for role in [SpineA, SpineB, Chest] {
            if names(role).is_some() {
                along += (at(role) - below).norm();
                below = at(role);
                between.push((role, along));
            }
        }
        let (_, total) = between.pop().expect("a chest");
        let spine = between
            .iter()
            .min_by(|a, b| {
                (a.1 / total - spine_share)
                    .abs()
                    .total_cmp(&(b.1 / total - spine_share).abs())
            })
            .map(|&(role, _)| role);
        for (seed, scale) in [(0, 1.0), (4, 1.0), (5, 0.01)] {
            let what = format!("{vocabulary} without names (order {seed}, {scale} units per cm)");
            let (text, world) = write_rig(names, scale, seed);
            let bvh = Bvh::parse(&mocap_data::without_names(&text)).unwrap();
            let skeleton = mocap_skeleton::Skeleton::from_bvh(&bvh, 1.0).unwrap();
            let draft = mocap_skeleton::JointMap::draft(&skeleton, None);
            assert!(draft.by_structure, "{what}: {:?}", draft.problems);
            assert_guessed_where_the_rig_has(&what, &bvh, scale, &expected(names, spine, &world));
        }
        // Read by names, the draft says so.
        let (text, _) = write_rig(names, 1.0, 0);
        let skeleton =
            mocap_skeleton::Skeleton::from_bvh(&Bvh::parse(&text).unwrap(), 1.0).unwrap();
        assert!(
            !mocap_skeleton::JointMap::draft(&skeleton, None).by_structure,
            "{vocabulary} by names"
        );
    }
    // A joint marking the top of the head (Mixamo's `HeadTop_End`, nothing beyond it) in
    // place of the head's End Site: the head is still the joint below it.
    let (text, world) = write_rig(mixamo, 1.0, 0);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let top = lines
        .iter()
        .position(|l| l.trim() == "OFFSET 0 16 0")
        .expect("the head's End Site");
    assert_eq!(lines[top - 2].trim(), "End Site");
    let pad = lines[top - 2].replace("End Site", "");
    lines.splice(
        top - 2..=top + 1,
        [
            format!("{pad}JOINT HeadTop_End"),
            format!("{pad}{{"),
            format!("{pad}  OFFSET 0 16 0"),
            format!("{pad}  CHANNELS 3 Zrotation Yrotation Xrotation"),
            format!("{pad}  End Site"),
            format!("{pad}  {{"),
            format!("{pad}    OFFSET 0 0 0"),
            format!("{pad}  }}"),
            format!("{pad}}}"),
        ],
    );
    lines.last_mut().unwrap().push_str(" 0 0 0");
    let bvh = Bvh::parse(&mocap_data::without_names(&lines.join("\n"))).unwrap();
    let clip = MappedClip::new(&bvh, None).unwrap();
    let found = clip.resolved.motion_positions(&clip.motion)[0];
    let want = expected(mixamo, Some(SpineB), &world);
    for j in [joint::NECK, joint::HEAD] {
        assert!((found[j] - want[j]).norm() < 0.5, "{}", JOINT_NAMES[j]);
    }

    let (text, _) = write_rig(mixamo_no_toes, 1.0, 0);
    let no_toes = text.replace("OFFSET 0 -6 13", "OFFSET 0 0 0");
    let bvh = Bvh::parse(&mocap_data::without_names(&no_toes)).unwrap();
    let error = MappedClip::new(&bvh, None).unwrap_err().to_string();
    assert!(error.contains("left cannot be told from right"), "{error}");
}

#[test]
fn a_rig_with_no_length_is_refused_with_what_was_found() {
    let (text, _) = write_rig(mixamo, 1.0, 0);
    // Every offset and the root's position zero: all joints at one point.
    let zeroed: String = text
        .lines()
        .map(|line| {
            if line.trim_start().starts_with("OFFSET") {
                "OFFSET 0 0 0".to_string()
            } else if line
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_digit() || c == '-')
            {
                line.split_whitespace()
                    .map(|_| "0")
                    .collect::<Vec<_>>()
                    .join(" ")
            } else {
                line.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let bvh = Bvh::parse(&zeroed).unwrap();
    for map in [
        None,
        Some(
            mocap_skeleton::JointMap::guess(
                &mocap_skeleton::Skeleton::from_bvh(&bvh, 1.0).unwrap(),
            )
            .unwrap(),
        ),
    ] {
        match MappedClip::new(&bvh, map) {
            Err(SkeletonError::NoBody { what, .. }) => {
                assert!(what.contains("one point"), "{what}");
            }
            other => panic!("a rig of zero length must be refused: {other:?}"),
        }
    }
}

/// Mixamo without toe joints, each foot ending in an End Site of no length, as game rigs cut at
/// the ankle export.
fn mixamo_no_toes(role: Role) -> Option<String> {
    match role {
        Toe(_) => None,
        other => mixamo(other),
    }
}

#[test]
fn a_rig_with_no_toes_gets_them_ahead_of_the_ankles() {
    let reference = mocap_skeleton::Body::reference();
    let foot_over_shin = reference.length(joint::LEFT_TOE) / reference.length(joint::LEFT_FOOT);
    for (seed, scale) in [(0, 1.0), (3, 0.01)] {
        let (text, world) = write_rig(mixamo_no_toes, scale, seed);
        // The End Site the writer gives a leaf foot (where the toe would be), made no length.
        let toe_end = Vector3::new(0.0, -6.0, 13.0) * scale;
        let written = format!("OFFSET {} {} {}", toe_end.x, toe_end.y, toe_end.z);
        assert_eq!(text.matches(&written).count(), 2, "{text}");
        let text = text.replace(&written, "OFFSET 0 0 0");
        let bvh = Bvh::parse(&text).unwrap();
        let draft = mocap_skeleton::JointMap::draft(
            &mocap_skeleton::Skeleton::from_bvh(&bvh, 1.0).unwrap(),
            None,
        );
        assert!(draft.problems.is_empty(), "{:?}", draft.problems);
        for toe in ["LeftToe", "RightToe"] {
            assert!(
                draft.virtual_points.iter().any(|v| v.starts_with(toe)),
                "{toe} is virtual: {:?}",
                draft.virtual_points
            );
        }
        let clip = MappedClip::new(&bvh, None).unwrap();
        let found = clip.resolved.motion_positions(&clip.motion)[0];
        let want = expected(mixamo_no_toes, Some(SpineA), &world);
        for j in 0..JOINT_COUNT {
            if j == joint::LEFT_TOE || j == joint::RIGHT_TOE {
                continue;
            }
            assert!((found[j] - want[j]).norm() < 1e-6, "{}", JOINT_NAMES[j]);
        }
        for [_, leg, foot, toe] in joint::LEGS {
            let shin = (found[foot] - found[leg]).norm();
            let ahead = found[toe] - found[foot];
            assert!(
                (ahead.norm() - foot_over_shin * shin).abs() < 1e-6,
                "{}: {} cm ahead of the ankle, shin {shin}",
                JOINT_NAMES[toe],
                ahead.norm()
            );
            // Ahead is +Z (the template faces +Z); the shins lean 1.4 degrees, and so may it.
            let angle = ahead.angle(&Vector3::z()).to_degrees();
            assert!(
                angle < 2.0,
                "{}: {angle} degrees off ahead",
                JOINT_NAMES[toe]
            );
        }
    }
}

/// Mixamo with feet named as no vocabulary names them.
fn mixamo_odd_feet(role: Role) -> Option<String> {
    match role {
        Foot(x) => Some(sided(x, "LeftTarsus", "RightTarsus")),
        other => mixamo(other),
    }
}

/// Neither names nor structure read it: its feet are named as no vocabulary names them, and
/// its left hand is 20 cm longer than its right, so its arms do not mirror each other.
#[test]
fn a_rig_the_guess_cannot_read_gets_a_draft_map_to_complete() {
    let (text, mut world) = write_rig(mixamo_odd_feet, 1.0, 0);
    let left_hand = "OFFSET 24 0 0";
    assert_eq!(text.matches(left_hand).count(), 1, "{text}");
    let text = text.replace(left_hand, "OFFSET 44 0 0");
    for (role, at) in &mut world {
        if matches!(role, Hand(Side::L) | Finger(Side::L)) {
            at.x += 20.0;
        }
    }
    let bvh = Bvh::parse(&text).unwrap();
    let error = MappedClip::new(&bvh, None).unwrap_err().to_string();
    assert!(error.contains("no Left foot or ankle"), "{error}");
    assert!(
        error.contains("structure does not say either") && error.contains("the arms"),
        "{error}"
    );
    assert!(error.contains("--print-map"), "{error}");
    let draft = mocap_skeleton::JointMap::draft(
        &mocap_skeleton::Skeleton::from_bvh(&bvh, 1.0).unwrap(),
        None,
    );
    let toml = draft.to_toml();
    // What was found is written as a map has it; the rest is marked to fill in.
    assert!(toml.contains("LeftHand = \"mixamorig:LeftHand\""), "{toml}");
    for missing in ["Hips", "LeftFoot", "RightUpLeg", "Head"] {
        assert!(
            toml.contains(&format!("# TODO {missing} = ")),
            "{missing}:\n{toml}"
        );
    }
    // The user fills each TODO line with the rig's joint, and the map reads and places it.
    let role_of = |canonical: &str| -> Role {
        let side = if canonical.starts_with("Left") {
            Side::L
        } else {
            Side::R
        };
        match canonical
            .trim_start_matches("Left")
            .trim_start_matches("Right")
        {
            "Hips" => Hips,
            "Spine" => SpineA,
            "Spine1" => Chest,
            "Neck" => Neck,
            "Head" => Head,
            "UpLeg" => Thigh(side),
            "Leg" => Shin(side),
            "Foot" => Foot(side),
            "Toe" => Toe(side),
            other => panic!("{other} was found by the guess"),
        }
    };
    let filled: String = toml
        .lines()
        .map(|line| match line.strip_prefix("# TODO ") {
            Some(todo) => {
                let canonical = todo.split(' ').next().unwrap();
                let name = mixamo_odd_feet(role_of(canonical)).unwrap();
                format!("{canonical} = {name:?}\n")
            }
            None => format!("{line}\n"),
        })
        .collect();
    let map = mocap_skeleton::JointMap::from_toml(&filled, "filled draft")
        .unwrap_or_else(|e| panic!("{e}\n{filled}"));
    let clip = MappedClip::new(&bvh, Some(map)).unwrap();
    let found = clip.resolved.motion_positions(&clip.motion)[0];
    let want = expected(mixamo_odd_feet, Some(SpineA), &world);
    for j in 0..JOINT_COUNT {
        assert!((found[j] - want[j]).norm() < 0.5, "{}", JOINT_NAMES[j]);
    }
}
