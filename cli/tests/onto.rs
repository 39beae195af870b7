//! `mocap retarget --onto rig.bvh` as an animator runs it: a clip written on their own
//! character. The output must be the rig itself (names, hierarchy, offsets, channels, units),
//! its ankles and toes where the retargeted answer plants them, its bones along the answer's,
//! and the same world pose whatever the rig's rest pose (A-pose), its joints' local axes
//! (rolled), its up axis and its unit.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::{Path, PathBuf};

use common::{FeetInFile, cli_ok};
use mocap_dataset::retarget_baseline_onto;
use mocap_io::Bvh;
use mocap_skeleton::nalgebra::{Rotation3, UnitQuaternion, Vector3};
use mocap_skeleton::{Body, JointMap, MappedClip, PARENTS, Positions, joint};

/// A joint of a rig written by these tests: name, parent, offset (cm, Y up, facing +Z), End
/// Site.
struct RigJoint {
    name: String,
    parent: Option<usize>,
    offset: Vector3<f64>,
    end: Option<Vector3<f64>>,
}

/// A humanoid in one of two vocabularies (Unreal mannequin, Mixamo), with what real rigs carry
/// beside the mapped joints: a three-joint spine, clavicles, an upper-arm twist bone, a thumb
/// and a middle finger.
fn humanoid(mixamo: bool) -> Vec<RigJoint> {
    let name = |unreal: &str, mixamo_name: &str| {
        if mixamo {
            format!("mixamorig:{mixamo_name}")
        } else {
            unreal.to_string()
        }
    };
    let mut joints: Vec<RigJoint> = Vec::new();
    let add = |joints: &mut Vec<RigJoint>,
               name: String,
               parent: Option<usize>,
               o: [f64; 3],
               end: Option<[f64; 3]>| {
        joints.push(RigJoint {
            name,
            parent,
            offset: Vector3::from(o),
            end: end.map(Vector3::from),
        });
        joints.len() - 1
    };
    let hips = add(
        &mut joints,
        name("pelvis", "Hips"),
        None,
        [0.0, 95.0, 0.0],
        None,
    );
    for (x, l, side) in [(1.0, "l", "Left"), (-1.0, "r", "Right")] {
        let thigh = add(
            &mut joints,
            name(&format!("thigh_{l}"), &format!("{side}UpLeg")),
            Some(hips),
            [9.0 * x, -6.0, 0.0],
            None,
        );
        let calf = add(
            &mut joints,
            name(&format!("calf_{l}"), &format!("{side}Leg")),
            Some(thigh),
            [0.0, -42.0, 1.0],
            None,
        );
        let foot = add(
            &mut joints,
            name(&format!("foot_{l}"), &format!("{side}Foot")),
            Some(calf),
            [0.0, -41.0, -2.0],
            None,
        );
        add(
            &mut joints,
            name(&format!("ball_{l}"), &format!("{side}ToeBase")),
            Some(foot),
            [0.0, -6.0, 13.0],
            Some([0.0, 0.0, 5.0]),
        );
    }
    let spine1 = add(
        &mut joints,
        name("spine_01", "Spine"),
        Some(hips),
        [0.0, 9.0, -1.0],
        None,
    );
    let spine2 = add(
        &mut joints,
        name("spine_02", "Spine1"),
        Some(spine1),
        [0.0, 10.0, 0.0],
        None,
    );
    let chest = add(
        &mut joints,
        name("spine_03", "Spine2"),
        Some(spine2),
        [0.0, 11.0, 1.0],
        None,
    );
    let neck = add(
        &mut joints,
        name("neck_01", "Neck"),
        Some(chest),
        [0.0, 14.0, 0.0],
        None,
    );
    add(
        &mut joints,
        name("head", "Head"),
        Some(neck),
        [0.0, 9.0, 1.0],
        Some([0.0, 16.0, 0.0]),
    );
    for (x, l, side) in [(1.0, "l", "Left"), (-1.0, "r", "Right")] {
        let clavicle = add(
            &mut joints,
            name(&format!("clavicle_{l}"), &format!("{side}Shoulder")),
            Some(chest),
            [3.0 * x, 11.0, 0.0],
            None,
        );
        let upper = add(
            &mut joints,
            name(&format!("upperarm_{l}"), &format!("{side}Arm")),
            Some(clavicle),
            [14.0 * x, 0.0, 0.0],
            None,
        );
        add(
            &mut joints,
            name(
                &format!("upperarm_twist_01_{l}"),
                &format!("{side}ArmTwist"),
            ),
            Some(upper),
            [12.0 * x, 0.0, 0.0],
            Some([5.0 * x, 0.0, 0.0]),
        );
        let fore = add(
            &mut joints,
            name(&format!("lowerarm_{l}"), &format!("{side}ForeArm")),
            Some(upper),
            [28.0 * x, 0.0, 0.0],
            None,
        );
        let hand = add(
            &mut joints,
            name(&format!("hand_{l}"), &format!("{side}Hand")),
            Some(fore),
            [24.0 * x, 0.0, 0.0],
            None,
        );
        add(
            &mut joints,
            name(&format!("thumb_01_{l}"), &format!("{side}HandThumb1")),
            Some(hand),
            [3.0 * x, -1.0, 3.0],
            Some([0.0, 0.0, 3.0]),
        );
        add(
            &mut joints,
            name(&format!("middle_01_{l}"), &format!("{side}HandMiddle1")),
            Some(hand),
            [9.0 * x, 0.0, 0.5],
            Some([4.0 * x, 0.0, 0.0]),
        );
    }
    reorder_depth_first(joints)
}

/// The upper arm in either vocabulary (`upperarm_l`, `mixamorig:LeftArm`; not the twist bone
/// or the forearm).
fn is_upper_arm(name: &str) -> bool {
    (name.contains("upperarm_") && !name.contains("twist"))
        || (name.ends_with("Arm") && !name.contains("Fore"))
}

/// BVH lists joints depth first; the builder above adds them side by side.
fn reorder_depth_first(joints: Vec<RigJoint>) -> Vec<RigJoint> {
    let mut order = Vec::new();
    let mut stack = vec![0];
    while let Some(j) = stack.pop() {
        order.push(j);
        let children: Vec<usize> = (0..joints.len())
            .filter(|&c| joints[c].parent == Some(j))
            .collect();
        stack.extend(children.into_iter().rev());
    }
    let new_index = |old: usize| order.iter().position(|&o| o == old).unwrap();
    order
        .iter()
        .map(|&old| RigJoint {
            name: joints[old].name.clone(),
            parent: joints[old].parent.map(new_index),
            offset: joints[old].offset,
            end: joints[old].end,
        })
        .collect()
}

/// Turns the offsets of every joint below `joint` (and their End Sites) by `turn`: the same
/// rig with that part of it posed otherwise at rest.
fn turn_below(joints: &mut [RigJoint], joint: usize, turn: &Rotation3<f64>) {
    for j in joint + 1..joints.len() {
        let mut a = joints[j].parent;
        while let Some(p) = a {
            if p == joint {
                joints[j].offset = turn * joints[j].offset;
                joints[j].end = joints[j].end.map(|e| turn * e);
                break;
            }
            a = joints[p].parent;
        }
    }
}

/// The rig as BVH text: lengths divided by `cm_per_unit`, turned by `world` (Z up, say), the
/// root with six channels and the others three (ZYX), and `frames` frames of zero rotations
/// but for `rotations` (joint, ZYX angles in degrees).
fn rig_text(
    joints: &[RigJoint],
    cm_per_unit: f64,
    world: &Rotation3<f64>,
    frames: usize,
    rotations: &[(usize, [f64; 3])],
) -> String {
    let v = |p: Vector3<f64>| {
        let p = world * p / cm_per_unit;
        format!("{} {} {}", p.x, p.y, p.z)
    };
    let mut text = String::from("HIERARCHY\n");
    let depth = |j: usize| std::iter::successors(joints[j].parent, |&p| joints[p].parent).count();
    for j in 0..joints.len() {
        let pad = "  ".repeat(depth(j));
        if j > 0 {
            // Close the joints this one is not below.
            let mut open = depth(j - 1);
            while open >= depth(j) {
                text += &format!("{}}}\n", "  ".repeat(open));
                if open == 0 {
                    break;
                }
                open -= 1;
            }
        }
        let keyword = if j == 0 { "ROOT" } else { "JOINT" };
        text += &format!("{pad}{keyword} {}\n{pad}{{\n", joints[j].name);
        text += &format!("{pad}  OFFSET {}\n", v(joints[j].offset));
        text += &format!(
            "{pad}  CHANNELS {}\n",
            if j == 0 {
                "6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
            } else {
                "3 Zrotation Yrotation Xrotation"
            }
        );
        if let Some(end) = joints[j].end {
            text += &format!(
                "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {}\n{pad}  }}\n",
                v(end)
            );
        }
    }
    for open in (0..=depth(joints.len() - 1)).rev() {
        text += &format!("{}}}\n", "  ".repeat(open));
    }
    text += &format!("MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n");
    for _ in 0..frames {
        let mut values = Vec::new();
        for j in 0..joints.len() {
            if j == 0 {
                values.push(v(joints[0].offset));
            }
            let angles = rotations
                .iter()
                .find(|(r, _)| *r == j)
                .map_or([0.0; 3], |(_, a)| *a);
            values.push(format!("{} {} {}", angles[0], angles[1], angles[2]));
        }
        text += &values.join(" ");
        text += "\n";
    }
    text
}

fn folder() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("onto");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `retarget --onto` with the baseline method (the answer the tests compare with is the
/// baseline's); returns the output's path and the JSON report.
fn onto(source: &Path, rig: &Path, name: &str, extra: &[&str]) -> (PathBuf, serde_json::Value) {
    let out = folder().join(format!("{name}-out.bvh"));
    let mut args = vec![
        "retarget",
        source.to_str().unwrap(),
        "--onto",
        rig.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--force",
        "--json",
        "--method",
        "baseline",
    ];
    args.extend_from_slice(extra);
    let report = serde_json::from_slice(&cli_ok(&args)).unwrap();
    (out, report)
}

fn write(name: &str, text: &str) -> PathBuf {
    let path = folder().join(format!("{name}.bvh"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The output is the rig: the same joints, parents, channels (the root's positions added if
/// it had none), End Sites and offsets (an axis with a position channel is written 0: the
/// channel replaces it), and the source's frames and rate.
fn assert_is_the_rig(out: &Path, rig: &Path, source: &MappedClip) {
    let (out_bvh, rig_bvh) = (Bvh::read_file(out).unwrap(), Bvh::read_file(rig).unwrap());
    assert_eq!(out_bvh.joints().len(), rig_bvh.joints().len());
    for (a, b) in out_bvh.joints().iter().zip(rig_bvh.joints()) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.parent, b.parent, "{}", a.name);
        assert_eq!(a.channels, b.channels, "{}", a.name);
        assert_eq!(a.end_site.is_some(), b.end_site.is_some(), "{}", a.name);
        if let (Some(x), Some(y)) = (a.end_site, b.end_site) {
            assert!(
                (Vector3::from(x) - Vector3::from(y)).norm() < 1e-9,
                "{}",
                a.name
            );
        }
        for axis in 0..3 {
            let replaced = b
                .channels
                .iter()
                .any(|c| !c.is_rotation() && c.axis() == axis);
            let want = if replaced { 0.0 } else { b.offset[axis] };
            assert!(
                (a.offset[axis] - want).abs() < 1e-9,
                "{} offset {:?} vs {:?}",
                a.name,
                a.offset,
                b.offset
            );
        }
    }
    assert_eq!(out_bvh.frame_count(), source.motion.frame_count());
    assert!((out_bvh.fps() - source.motion.fps()).abs() < 1e-6);
}

/// The answer `--onto` fits the rig to, computed here from the libraries: the baseline onto the
/// rig's body (every bone its length in the rig's rest pose), 60 fps, Y up.
fn answer(
    source: &MappedClip,
    rig: &MappedClip,
    first_frame_rest: bool,
) -> (Vec<Positions>, Vec<[bool; 4]>) {
    let skeleton = rig.motion.skeleton();
    let (t, r) = if first_frame_rest && rig.motion.frame_count() > 0 {
        (
            rig.motion.translations(0).to_vec(),
            rig.motion.rotations(0).to_vec(),
        )
    } else {
        (
            skeleton.offsets().to_vec(),
            vec![UnitQuaternion::identity(); skeleton.len()],
        )
    };
    let (p, w) = skeleton.forward_kinematics(&t, &r);
    let body = Body::measure(&rig.resolved.canonical_positions(&p, &w));
    let baseline = retarget_baseline_onto(&source.motion, &source.map, &body).unwrap();
    (baseline.retargeted.positions, baseline.contacts)
}

/// The output's mapped points at the file's own rate, turned back to Y up, and its rate.
fn written_points(out: &Path, map: &JointMap, to_y_up: &Rotation3<f64>) -> (Vec<Positions>, f64) {
    let written = MappedClip::read(out, Some(map.clone())).unwrap();
    let points = written.resolved.motion_positions(&written.motion);
    let points = points.iter().map(|f| f.map(|p| to_y_up * p)).collect();
    (points, written.motion.fps())
}

/// Bones whose direction the rig takes from the answer exactly: the spine's chain and the
/// arms below the shoulder (the legs bend to plant the feet; the hip and shoulder links have
/// the rig's own shape).
const ALONG_THE_ANSWER: [usize; 10] = [
    joint::SPINE1,
    joint::NECK,
    joint::HEAD,
    joint::LEFT_FORE_ARM,
    joint::LEFT_HAND,
    joint::LEFT_HAND_END,
    joint::RIGHT_FORE_ARM,
    joint::RIGHT_HAND,
    joint::RIGHT_HAND_END,
    joint::SPINE,
];

/// The rig's ankles and toes within `feet_bound` cm of the answer's on every frame, its hips
/// across as near, its bones along the answer's (0.5 degrees), and its planted feet held.
/// Frames of the file that fall between the answer's 60 fps frames are interpolated, so
/// they are compared for the feet held only.
fn assert_follows(
    (points, fps): &(Vec<Positions>, f64),
    answer: &[Positions],
    contacts: &[[bool; 4]],
    what: &str,
    feet_bound: f64,
) {
    let at_60fps = points.iter().enumerate().filter_map(|(k, p)| {
        let frame = k as f64 * 60.0 / fps;
        ((frame - frame.round()).abs() < 1e-9).then(|| (p, &answer[frame.round() as usize]))
    });
    let (mut feet, mut across, mut angle) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut worst_foot = (0, 0);
    for (frame, (p, a)) in at_60fps.enumerate() {
        for j in [
            joint::LEFT_FOOT,
            joint::LEFT_TOE,
            joint::RIGHT_FOOT,
            joint::RIGHT_TOE,
        ] {
            if (p[j] - a[j]).norm() > feet {
                feet = (p[j] - a[j]).norm();
                worst_foot = (frame, j);
            }
        }
        let d = p[joint::HIPS] - a[joint::HIPS];
        across = across.max(d.x.hypot(d.z));
        for &j in &ALONG_THE_ANSWER {
            let parent = PARENTS[j].unwrap();
            let (u, v) = (p[j] - p[parent], a[j] - a[parent]);
            angle = angle.max(u.angle(&v).to_degrees());
        }
    }
    eprintln!(
        "{what}: feet within {feet:.3} cm (worst: {} at the answer's frame {}), hips across \
         {across:.3} cm, bones {angle:.3} degrees",
        mocap_skeleton::JOINT_NAMES[worst_foot.1],
        worst_foot.0
    );
    assert!(
        feet < feet_bound,
        "{what}: an ankle or toe {feet} cm from the answer's"
    );
    assert!(
        across < feet_bound,
        "{what}: the hips {across} cm across from the answer's"
    );
    assert!(
        angle < 0.5,
        "{what}: a bone {angle} degrees from the answer's"
    );
    let held = FeetInFile::measure(points, *fps, contacts);
    assert!(
        held.over_half_cm == 0 && held.deepest < 0.1,
        "{what}: {held:?}"
    );
}

/// World positions of every joint of a written file, in cm (its own unit), Y up.
fn world(out: &Path, cm_per_unit: f64, to_y_up: &Rotation3<f64>) -> Vec<Vec<Vector3<f64>>> {
    let motion =
        mocap_skeleton::Motion::from_bvh(&Bvh::read_file(out).unwrap(), cm_per_unit).unwrap();
    motion
        .world_positions()
        .into_iter()
        .map(|f| f.into_iter().map(|p| to_y_up * p).collect())
        .collect()
}

fn worst_apart(a: &[Vec<Vector3<f64>>], b: &[Vec<Vector3<f64>>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).norm()))
        .fold(0.0, f64::max)
}

#[test]
fn written_rigs_get_the_motion_in_their_own_skeleton_whatever_their_rest_axes_and_units() {
    let Some(data) = mocap_data::mocap_data(
        "written_rigs_get_the_motion_in_their_own_skeleton_whatever_their_rest_axes_and_units",
    ) else {
        return;
    };
    let source_path = data.join("fixtures/cmu21_walk.bvh");
    let source = MappedClip::read(&source_path, None).unwrap();
    let identity = Rotation3::identity();
    for mixamo in [false, true] {
        let vocabulary = if mixamo { "mixamo" } else { "unreal" };
        let joints = humanoid(mixamo);
        let plain = write(
            &format!("{vocabulary}-tpose"),
            &rig_text(&joints, 1.0, &identity, 1, &[]),
        );
        let (out, report) = onto(&source_path, &plain, &format!("{vocabulary}-tpose"), &[]);
        assert_is_the_rig(&out, &plain, &source);
        let rig = MappedClip::read(&plain, None).unwrap();
        let (answer, contacts) = answer(&source, &rig, true);
        assert_follows(
            &written_points(&out, &rig.map, &identity),
            &answer,
            &contacts,
            vocabulary,
            0.5,
        );
        assert!(
            report["onto"]["feet_worst_cm"].as_f64().unwrap() < 0.5,
            "{report}"
        );
        let tpose = world(&out, 1.0, &identity);

        // Local axes rolled a quarter turn about the upper arms and thighs, the children's
        // offsets turned back, so the rest pose stands the same in the world: the output must
        // stand the same too, every joint (the thumbs and twist bones show any roll).
        let mut rolled = humanoid(mixamo);
        let mut rolls = Vec::new();
        for (j, roll) in rolled
            .iter()
            .enumerate()
            .map(|(j, r)| (j, r.name.clone()))
            .collect::<Vec<_>>()
        {
            let (turn, angles) = if is_upper_arm(&roll) {
                (
                    Rotation3::from_axis_angle(&Vector3::x_axis(), 90f64.to_radians()),
                    [0.0, 0.0, 90.0],
                )
            } else if roll.contains("thigh") || roll.ends_with("UpLeg") {
                (
                    Rotation3::from_axis_angle(&Vector3::y_axis(), 90f64.to_radians()),
                    [0.0, 90.0, 0.0],
                )
            } else {
                continue;
            };
            turn_below(&mut rolled, j, &turn.inverse());
            rolls.push((j, angles));
        }
        assert_eq!(rolls.len(), 4, "two upper arms and two thighs rolled");
        let rolled_path = write(
            &format!("{vocabulary}-rolled"),
            &rig_text(&rolled, 1.0, &identity, 1, &rolls),
        );
        let (out, _) = onto(
            &source_path,
            &rolled_path,
            &format!("{vocabulary}-rolled"),
            &[],
        );
        assert_is_the_rig(&out, &rolled_path, &source);
        let apart = worst_apart(&world(&out, 1.0, &identity), &tpose);
        // Both are solved to the IK's 1e-3 cm along other floating-point paths.
        assert!(
            apart < 1e-3,
            "{vocabulary}: rolled axes moved a joint {apart} cm"
        );

        // Z up in metres, and a bare skeleton with no frame: the same motion.
        let z_up = Rotation3::from_axis_angle(&Vector3::x_axis(), 90f64.to_radians());
        let metres = write(
            &format!("{vocabulary}-z-up-m"),
            &rig_text(&joints, 100.0, &z_up, 0, &[]),
        );
        let (out, report) = onto(&source_path, &metres, &format!("{vocabulary}-z-up-m"), &[]);
        assert_eq!(report["onto"]["up"], "z", "{report}");
        assert_is_the_rig(&out, &metres, &source);
        let apart = worst_apart(&world(&out, 100.0, &z_up.inverse()), &tpose);
        // The same motion to the IK's 1e-3 cm (metres print other digits).
        assert!(
            apart < 1e-3,
            "{vocabulary}: Z up in metres stands {apart} cm apart"
        );

        // An A-pose: arms 40 degrees down at rest. The mapped points and the bones follow the
        // answer as from the T-pose, and the hands take the source's twist as the T-pose rig's
        // do (the thumb shows it; 15 degrees apart before the source's twist was carried).
        let mut apose = humanoid(mixamo);
        for j in 0..apose.len() {
            let name = apose[j].name.clone();
            let left = name.ends_with("_l") || name.contains("Left");
            if is_upper_arm(&name) {
                let angle = if left { -40f64 } else { 40.0 };
                turn_below(
                    &mut apose,
                    j,
                    &Rotation3::from_axis_angle(&Vector3::z_axis(), angle.to_radians()),
                );
            }
        }
        let apose_path = write(
            &format!("{vocabulary}-apose"),
            &rig_text(&apose, 1.0, &identity, 1, &[]),
        );
        let (out, _) = onto(
            &source_path,
            &apose_path,
            &format!("{vocabulary}-apose"),
            &[],
        );
        let rig = MappedClip::read(&apose_path, None).unwrap();
        assert_follows(
            &written_points(&out, &rig.map, &identity),
            &answer,
            &contacts,
            &format!("{vocabulary} A-pose"),
            0.5,
        );
        let apose_world = world(&out, 1.0, &identity);
        let thumbs: Vec<usize> = (0..joints.len())
            .filter(|&j| joints[j].name.contains("humb"))
            .collect();
        let mut twist = 0.0_f64;
        for (a, t) in apose_world.iter().zip(&tpose) {
            for &thumb in &thumbs {
                let hand = joints[thumb].parent.unwrap();
                let fore = joints[hand].parent.unwrap();
                let axis = (t[hand] - t[fore]).normalize();
                let across = |p: &[Vector3<f64>]| {
                    let v = p[thumb] - p[hand];
                    v - axis * axis.dot(&v)
                };
                twist = twist.max(across(a).angle(&across(t)).to_degrees());
            }
        }
        eprintln!(
            "{vocabulary}: A-pose hands turned {twist:.1} degrees about themselves from the T-pose rig's"
        );
        assert!(
            twist < 5.0,
            "{vocabulary}: an A-pose hand turned {twist} degrees about itself"
        );
    }
}

#[test]
fn real_rigs_take_each_others_motion() {
    let Some(data) = mocap_data::mocap_data("real_rigs_take_each_others_motion") else {
        return;
    };
    let identity = Rotation3::identity();
    // The mocapbank rig (the CMU 3dsMax skeleton, its rest its first frame, a captured pose)
    // takes a 120 fps CMU clip. (LocomotionFlat04 is not the clip: from its frame 2,332 it
    // holds a placeholder pose, the root at (0, 2, 0), for 95 frames after a 150-degree jump;
    // a straight-legged pose no rig of another pelvis can plant to 0.5 cm, and a jump any
    // 120 fps file slides through.)
    for (clip, rig, feet_bound) in [
        (
            "fixtures/cmu21_walk.bvh",
            "fixtures/bandai22_walk_happy_002.bvh",
            0.5,
        ),
        (
            "fixtures/bandai22_walk_happy_002.bvh",
            "cmu31/pfnn_holden/rest.bvh",
            0.5,
        ),
        (
            "cmu31/pfnn_holden/LocomotionFlat09_000.bvh",
            "fixtures/mocapbank19_test.bvh",
            0.5,
        ),
    ] {
        let (source_path, rig_path) = (data.join(clip), data.join(rig));
        let source = MappedClip::read(&source_path, None).unwrap();
        let name = Path::new(rig).file_stem().unwrap().to_str().unwrap();
        let (out, report) = onto(&source_path, &rig_path, name, &[]);
        assert_is_the_rig(&out, &rig_path, &source);
        let rig = MappedClip::read(&rig_path, None).unwrap();
        let (answer, contacts) = answer(&source, &rig, true);
        let what = format!("{clip} onto {rig}", rig = rig.map.name);
        eprintln!("{what}: {}", report["onto"]);
        assert_follows(
            &written_points(&out, &rig.map, &identity),
            &answer,
            &contacts,
            &what,
            feet_bound,
        );
    }
}

/// World rotations of every joint of a file, per frame, in its own world.
fn world_rotations(path: &Path) -> Vec<Vec<UnitQuaternion<f64>>> {
    let motion = mocap_skeleton::Motion::from_bvh(&Bvh::read_file(path).unwrap(), 1.0).unwrap();
    (0..motion.frame_count())
        .map(|f| {
            let (_, world) = motion
                .skeleton()
                .forward_kinematics(motion.translations(f), motion.rotations(f));
            world
        })
        .collect()
}

/// Positions fix no turn of the head (its point is its joint) and no twist of a hand or foot
/// about its bone; the source knows them. A source whose head looks 60 degrees aside, whose
/// hands twist 45 degrees and whose feet roll 20 degrees about their bones (turns that move
/// no mapped point, so the answer's positions do not show them) must give the rig the same.
#[test]
fn the_head_hands_and_feet_turn_as_the_source_turns_them() {
    let Some(data) =
        mocap_data::mocap_data("the_head_hands_and_feet_turn_as_the_source_turns_them")
    else {
        return;
    };
    let walk = MappedClip::read(data.join("fixtures/cmu21_walk.bvh"), None).unwrap();
    let mut motion = walk.motion.clone();
    let skeleton = motion.skeleton().clone();
    let index = |name: &str| skeleton.names().iter().position(|n| n == name).unwrap();
    // Each turn about the bone the point beyond it lies along (the hand's virtual end is on
    // its x, the toe where its offset says), or about the head's up.
    let along = |joint: &str, child: Option<&str>| match child {
        Some(c) => skeleton.offsets()[index(c)],
        None => Vector3::x() * if joint.starts_with("Left") { 1.0 } else { -1.0 },
    };
    let turns = [
        ("Head", Vector3::y(), 60.0),
        ("LeftHand", along("LeftHand", None), 45.0),
        ("RightHand", along("RightHand", None), -45.0),
        ("LeftFoot", along("LeftFoot", Some("LeftToeBase")), 20.0),
        ("RightFoot", along("RightFoot", Some("RightToeBase")), -20.0),
    ];
    for f in 0..motion.frame_count() {
        for (name, axis, degrees) in &turns {
            let turn = UnitQuaternion::from_axis_angle(
                &mocap_skeleton::nalgebra::Unit::new_normalize(*axis),
                f64::to_radians(*degrees),
            );
            let r = &mut motion.rotations_mut(f)[index(name)];
            *r *= turn;
        }
    }
    let source_path = write("turned-source", &motion.to_bvh(1.0).to_text());
    let turned = MappedClip::read(&source_path, None).unwrap();
    // The turns move no mapped point.
    let (a, b) = (
        walk.resolved.motion_positions(&walk.motion),
        turned.resolved.motion_positions(&turned.motion),
    );
    let moved = a
        .iter()
        .zip(&b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).norm()))
        .fold(0.0, f64::max);
    assert!(moved < 1e-6, "the turns moved a mapped point {moved} cm");

    let rig_path = write(
        "turned-rig",
        &rig_text(&humanoid(false), 1.0, &Rotation3::identity(), 1, &[]),
    );
    let (out, _) = onto(&source_path, &rig_path, "turned", &[]);
    let rig = MappedClip::read(&rig_path, None).unwrap();
    let (rig_world, source_world) = (world_rotations(&out), world_rotations(&source_path));
    let positions = world(&out, 1.0, &Rotation3::identity());
    assert_eq!(rig_world.len(), source_world.len());
    let rig_joint = |c: usize| rig.resolved.points[c].joint;
    let source_joint = |c: usize| turned.resolved.points[c].joint;
    // The rig's rest is zero rotations facing +Z, as the source's zero pose: the rig's world
    // rotations should be the source's. The head whole; a hand or foot about its bone only
    // (the twist of the turn between the two, by swing-twist decomposition: the quaternion's
    // axis part along the bone), since its bone points where the answer has it.
    let mut worst = [0.0_f64; 5];
    for (f, (r, s)) in rig_world.iter().zip(&source_world).enumerate() {
        let head = (r[rig_joint(joint::HEAD)] * s[source_joint(joint::HEAD)].inverse()).angle();
        worst[0] = worst[0].max(head.to_degrees());
        for (k, (c, end)) in [
            (joint::LEFT_HAND, joint::LEFT_HAND_END),
            (joint::RIGHT_HAND, joint::RIGHT_HAND_END),
            (joint::LEFT_FOOT, joint::LEFT_TOE),
            (joint::RIGHT_FOOT, joint::RIGHT_TOE),
        ]
        .into_iter()
        .enumerate()
        {
            let (j, p) = (rig_joint(c), &positions[f]);
            let bone = match rig.resolved.points[end].source {
                mocap_skeleton::SourcePoint::Joint(_) => p[rig.resolved.points[end].joint] - p[j],
                _ => r[j] * rig.resolved.points[end].offset,
            }
            .normalize();
            let between = r[j] * s[source_joint(c)].inverse();
            let q = between.quaternion();
            let twist = 2.0 * q.imag().dot(&bone).abs().atan2(q.w.abs());
            worst[1 + k] = worst[1 + k].max(twist.to_degrees());
        }
    }
    eprintln!(
        "turned source: the rig's head is {:.2} degrees from the source's, its hands and feet \
         {:.2} / {:.2} / {:.2} / {:.2} degrees about their bones",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    for (what, w) in ["head", "left hand", "right hand", "left foot", "right foot"]
        .iter()
        .zip(worst)
    {
        assert!(w < 0.5, "the rig's {what} is {w} degrees from the source's");
    }
}
