//! `mocap inspect` as a user runs it: on real clips of every skeleton, on a rig no built-in map
//! knows, and on broken input.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(args)
        .output()
        .expect("the cli binary runs")
}

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mocap-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// World positions by plain 4x4 matrices, written apart from mocap-skeleton's quaternions:
/// position channels replace the offset, rotations multiply in channel order (degrees).
fn reference_positions(bvh_text: &str) -> Vec<Vec<[f64; 3]>> {
    type M = [[f64; 4]; 4];
    fn mul(a: &M, b: &M) -> M {
        let mut c = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        c
    }
    fn rotation(axis: usize, degrees: f64) -> M {
        let (s, c) = degrees.to_radians().sin_cos();
        let mut m = [[0.0; 4]; 4];
        m[3][3] = 1.0;
        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
        m[axis][axis] = 1.0;
        m[a][a] = c;
        m[a][b] = -s;
        m[b][a] = s;
        m[b][b] = c;
        m
    }
    let bvh = mocap_io::Bvh::parse(bvh_text).unwrap();
    (0..bvh.frame_count())
        .map(|f| {
            let mut world: Vec<M> = Vec::new();
            for (j, joint) in bvh.joints().iter().enumerate() {
                let mut local = [
                    [1.0, 0.0, 0.0, 0.0],
                    [0.0, 1.0, 0.0, 0.0],
                    [0.0, 0.0, 1.0, 0.0],
                    [0.0, 0.0, 0.0, 1.0],
                ];
                let mut translation = joint.offset;
                for (channel, value) in joint.channels.iter().zip(bvh.joint_values(f, j)) {
                    if channel.is_rotation() {
                        local = mul(&local, &rotation(channel.axis(), *value));
                    } else {
                        translation[channel.axis()] = *value;
                    }
                }
                for i in 0..3 {
                    local[i][3] = translation[i];
                }
                let m = match joint.parent {
                    Some(p) => mul(&world[p], &local),
                    None => local,
                };
                world.push(m);
            }
            world.iter().map(|m| [m[0][3], m[1][3], m[2][3]]).collect()
        })
        .collect()
}

/// `inspect --positions` on `clip` writes what an independent FK finds; `maps`: whether the
/// clip maps onto the canonical body (the positions need no map, and are written either way).
fn check_positions_csv(clip: &Path, maps: bool) {
    let dir = scratch_dir("csv");
    let csv = dir.join(format!(
        "{}.csv",
        clip.file_stem().unwrap().to_string_lossy()
    ));
    let out = cli(&[
        "inspect",
        clip.to_str().unwrap(),
        "--positions",
        csv.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(
        out.status.success(),
        maps,
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let expected = reference_positions(&std::fs::read_to_string(clip).unwrap());
    let bvh = mocap_io::Bvh::read_file(clip).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("frame,joint,x,y,z"));
    let mut count = 0;
    for (line, index) in lines.zip(0..) {
        let fields: Vec<&str> = line.split(',').collect();
        let (frame, joint) = (index / bvh.joints().len(), index % bvh.joints().len());
        assert_eq!(fields[0].parse::<usize>().unwrap(), frame);
        assert_eq!(fields[1], bvh.joints()[joint].name);
        for axis in 0..3 {
            let value: f64 = fields[2 + axis].parse().unwrap();
            let want = expected[frame][joint][axis];
            assert!(
                (value - want).abs() < 1e-6 * want.abs().max(1.0),
                "{}: frame {frame} {} {value} vs {want}",
                clip.display(),
                fields[1]
            );
        }
        count += 1;
    }
    assert_eq!(count, bvh.frame_count() * bvh.joints().len());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn positions_csv_matches_an_independent_forward_kinematics_on_every_skeleton() {
    let Some(data) = mocap_data::mocap_data(
        "positions_csv_matches_an_independent_forward_kinematics_on_every_skeleton",
    ) else {
        return;
    };
    for clip in [
        "fixtures/bandai22_walk_happy_002.bvh",
        "fixtures/cmu31_xia_neutral_16_000.bvh",
        "fixtures/cmu21_walk.bvh",
        "fixtures/mocapbank19_test.bvh",
    ] {
        check_positions_csv(&data.join(clip), true);
    }
}

#[test]
fn inspect_reports_map_frames_and_contacts_for_each_skeleton() {
    let Some(data) =
        mocap_data::mocap_data("inspect_reports_map_frames_and_contacts_for_each_skeleton")
    else {
        return;
    };
    for (clip, map, frames, fps) in [
        ("fixtures/bandai22_walk_happy_002.bvh", "bandai", 135, 30.0),
        (
            "cmu31/pfnn_holden/LocomotionFlat04_000.bvh",
            "cmu",
            2428,
            120.0,
        ),
        ("cmu21/content/walk.bvh", "cmu21", 162, 60.0),
        ("fixtures/mocapbank19_test.bvh", "cmu-3dsmax", 455, 30.0),
    ] {
        let path = data.join(clip);
        let out = cli(&["inspect", path.to_str().unwrap(), "--json"]);
        assert!(
            out.status.success(),
            "{clip}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(report["map"]["name"], map, "{clip}");
        assert_eq!(report["frames"], frames, "{clip}");
        assert_eq!(report["fps"], fps, "{clip}");
        let flags = report["contacts"]["flags"]["left toe"].as_str().unwrap();
        // Contacts are per frame at 60 fps.
        let expected_frames = ((frames - 1) as f64 * 60.0 / fps).floor() as usize + 1;
        assert_eq!(flags.len(), expected_frames, "{clip}");
        // Clean capture: next to no white noise on its joints, and its floor under its feet.
        let noise = report["capture"]["noise_cm_per_coordinate"]
            .as_f64()
            .unwrap();
        assert!(noise < 0.1, "{clip}: {noise} cm of noise");
        // Noisy or not is the pipeline's rule, read on the hips as normalized. A capture reset
        // (the whole pose jumping in a frame, as LocomotionFlat04_000 ends) reads to that rule
        // as noise on the hips, so a clip with jumps may be called noisy.
        let jumps = report["jumps"].as_array().map_or(0, Vec::len);
        if jumps == 0 {
            assert_eq!(report["capture"]["noisy"], false, "{clip}");
        }
        assert!(report["capture"]["floor_cm"].as_f64().unwrap().is_finite());
        let text = cli(&["inspect", path.to_str().unwrap()]);
        let text = String::from_utf8(text.stdout).unwrap();
        for needle in [
            "frames",
            "joint map",
            "LeftToe",
            "contacts",
            "left heel",
            "white noise",
        ] {
            assert!(text.contains(needle), "{clip}: no `{needle}` in\n{text}");
        }
    }
}

#[test]
fn inspect_says_how_noisy_a_capture_is() {
    let Some(data) = mocap_data::mocap_data("inspect_says_how_noisy_a_capture_is") else {
        return;
    };
    // The CMU walk with 1 cm of jitter (0.58 cm a coordinate) on its joints, written back on
    // its own rig; the fit onto the rig's bones keeps most of it.
    let dir = scratch_dir("inspect-noisy");
    let clip = data.join("cmu21/content/walk.bvh");
    let noisy = dir.join("noisy.bvh");
    let (clip, noisy) = (clip.to_str().unwrap(), noisy.to_str().unwrap());
    let out = cli(&[
        "retarget", clip, "--onto", clip, "--jitter", "1", "--method", "baseline", "--out", noisy,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = cli(&["inspect", noisy, "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let noise = report["capture"]["noise_cm_per_coordinate"]
        .as_f64()
        .unwrap();
    assert!((0.35..0.7).contains(&noise), "{noise} cm of noise");
    assert_eq!(report["capture"]["noisy"], true);
    let text = String::from_utf8(cli(&["inspect", noisy]).stdout).unwrap();
    assert!(
        text.contains("noisy, which `retarget --denoiser`"),
        "{text}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// A rig in Mixamo's naming (`mixamorig:` prefix, Spine2, finger joints): no built-in map
/// fits, so the names are read and the guess is shown.
const MIXAMO_LIKE: &str = "HIERARCHY
ROOT mixamorig:Hips
{
  OFFSET 0 100 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT mixamorig:Spine
  { OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT mixamorig:Spine1
    { OFFSET 0 12 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT mixamorig:Spine2
      { OFFSET 0 12 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT mixamorig:Neck
        { OFFSET 0 15 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT mixamorig:Head
          { OFFSET 0 10 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            { OFFSET 0 18 0 }
          }
        }
        JOINT mixamorig:LeftShoulder
        { OFFSET 5 12 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT mixamorig:LeftArm
          { OFFSET 12 0 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            JOINT mixamorig:LeftForeArm
            { OFFSET 28 0 0
              CHANNELS 3 Zrotation Xrotation Yrotation
              JOINT mixamorig:LeftHand
              { OFFSET 25 0 0
                CHANNELS 3 Zrotation Xrotation Yrotation
                JOINT mixamorig:LeftHandMiddle1
                { OFFSET 9 0 0
                  CHANNELS 3 Zrotation Xrotation Yrotation
                  End Site
                  { OFFSET 4 0 0 }
                }
              }
            }
          }
        }
        JOINT mixamorig:RightShoulder
        { OFFSET -5 12 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT mixamorig:RightArm
          { OFFSET -12 0 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            JOINT mixamorig:RightForeArm
            { OFFSET -28 0 0
              CHANNELS 3 Zrotation Xrotation Yrotation
              JOINT mixamorig:RightHand
              { OFFSET -25 0 0
                CHANNELS 3 Zrotation Xrotation Yrotation
                End Site
                { OFFSET -8 0 0 }
              }
            }
          }
        }
      }
    }
  }
  JOINT mixamorig:LeftUpLeg
  { OFFSET 9 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT mixamorig:LeftLeg
    { OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT mixamorig:LeftFoot
      { OFFSET 0 -42 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT mixamorig:LeftToeBase
        { OFFSET 0 -8 14
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          { OFFSET 0 0 6 }
        }
      }
    }
  }
  JOINT mixamorig:RightUpLeg
  { OFFSET -9 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT mixamorig:RightLeg
    { OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT mixamorig:RightFoot
      { OFFSET 0 -42 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        { OFFSET 0 -8 14 }
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
";

fn mixamo_file(dir: &Path) -> PathBuf {
    mixamo_file_of(dir, 2)
}

/// The Mixamo-like rig standing still for `frames` frames.
fn mixamo_file_of(dir: &Path, frames: usize) -> PathBuf {
    let channels = 6 + 3 * 21;
    let frame = vec!["0"; channels].join(" ") + "\n";
    let path = dir.join("mixamo.bvh");
    let header = MIXAMO_LIKE.replace("Frames: 2", &format!("Frames: {frames}"));
    std::fs::write(&path, header + &frame.repeat(frames)).unwrap();
    path
}

#[test]
fn a_rig_no_built_in_map_knows_is_guessed_from_its_names() {
    let dir = scratch_dir("guess");
    let path = mixamo_file(&dir);
    let out = cli(&["inspect", path.to_str().unwrap(), "--print-map"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for expected in [
        "joint map  guess (guessed from the joint names)",
        "Spine1        <- mixamorig:Spine2",
        "Spine         <- mixamorig:Spine\n",
        "LeftHandEnd   <- mixamorig:LeftHandMiddle1",
        "RightHandEnd  <- End Site of mixamorig:RightHand",
        "RightToe      <- End Site of mixamorig:RightFoot",
        "LeftArm       <- mixamorig:LeftArm",
        "LeftToe = \"mixamorig:LeftToeBase\"",
    ] {
        assert!(text.contains(expected), "no `{expected}` in\n{text}");
    }
    // The printed map is a valid map file that reads back.
    let toml_start = text.find("name = ").unwrap();
    let map_path = dir.join("map.toml");
    std::fs::write(&map_path, &text[toml_start..]).unwrap();
    let again = cli(&[
        "inspect",
        path.to_str().unwrap(),
        "--map",
        map_path.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A rig whose feet are named as no vocabulary names them is read from its structure, and
/// inspect says so.
#[test]
fn a_rig_whose_names_do_not_say_is_read_by_its_structure() {
    let dir = scratch_dir("structure");
    let path = dir.join("odd-feet.bvh");
    let frame = vec!["0"; 6 + 3 * 21].join(" ") + "\n";
    let text = MIXAMO_LIKE
        .replace("mixamorig:LeftFoot", "mixamorig:LeftTarsus")
        .replace("mixamorig:RightFoot", "mixamorig:RightTarsus")
        + &frame.repeat(2);
    std::fs::write(&path, text).unwrap();
    let out = cli(&["inspect", path.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for expected in [
        "joint map  guess (guessed from the rig's structure: its joint names do not say)",
        "LeftFoot      <- mixamorig:LeftTarsus\n",
        "RightFoot     <- mixamorig:RightTarsus\n",
        "LeftHand      <- mixamorig:LeftHand\n",
    ] {
        assert!(stdout.contains(expected), "no `{expected}` in\n{stdout}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A rig the guess cannot read is still shown: frames, hierarchy and positions need no map,
/// and in place of the map inspect says what it found, what is missing and how to write the
/// map, with a draft to complete. Its feet are named as no vocabulary names them, and its
/// left upper arm is 30 cm longer than its right, so its arms do not mirror each other.
#[test]
fn a_rig_that_does_not_map_still_shows_itself_and_how_to_map_it() {
    let dir = scratch_dir("unmapped");
    let path = dir.join("odd-feet.bvh");
    let frame = vec!["0"; 6 + 3 * 21].join(" ") + "\n";
    assert_eq!(MIXAMO_LIKE.matches("{ OFFSET 28 0 0").count(), 1);
    let text = MIXAMO_LIKE
        .replace("mixamorig:LeftFoot", "mixamorig:LeftTarsus")
        .replace("mixamorig:RightFoot", "mixamorig:RightTarsus")
        .replace("{ OFFSET 28 0 0", "{ OFFSET 58 0 0")
        + &frame.repeat(2);
    std::fs::write(&path, text).unwrap();
    let out = cli(&["inspect", path.to_str().unwrap(), "--print-map"]);
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no Left foot or ankle"), "{stderr}");
    for expected in [
        "frames     2 at 30 fps",
        "22 joints",
        "units      not known",
        "      mixamorig:LeftTarsus [rot zxy]",
        "joint map  none",
        "LeftHand      <- mixamorig:LeftHand\n",
        "LeftFoot      <- not found",
        "missing: no Left foot or ankle",
        "--print-map > my-rig.toml",
        "# TODO LeftFoot = ",
        "LeftArm = \"mixamorig:LeftArm\"",
    ] {
        assert!(stdout.contains(expected), "no `{expected}` in\n{stdout}");
    }
    let json = cli(&["inspect", path.to_str().unwrap(), "--json"]);
    assert_eq!(json.status.code(), Some(1));
    let report: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert!(report["map"].is_null(), "{report}");
    assert_eq!(report["frames"], 2);
    assert_eq!(report["joints"].as_array().unwrap().len(), 22);
    let missing = report["draft"]["missing"].as_array().unwrap();
    assert!(missing.iter().any(|m| m == "LeftFoot"), "{report}");
    assert_eq!(report["draft"]["found"]["RightHand"], "mixamorig:RightHand");
    check_positions_csv(&path, false);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_gives_a_clear_error_and_exit_code() {
    let dir = scratch_dir("errors");
    let broken = dir.join("broken.bvh");
    std::fs::write(
        &broken,
        MIXAMO_LIKE.replace("OFFSET 0 -45 0", "OFFSET 0 -4x5 0"),
    )
    .unwrap();
    let out = cli(&["inspect", broken.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let message = String::from_utf8_lossy(&out.stderr);
    let line = 1 + MIXAMO_LIKE
        .lines()
        .position(|l| l.contains("OFFSET 0 -45 0"))
        .unwrap();
    let column = 1 + MIXAMO_LIKE
        .lines()
        .nth(line - 1)
        .unwrap()
        .find("-45")
        .unwrap();
    let place = format!("broken.bvh:{line}:{column}: `-4x5` is not a number");
    assert!(message.contains(&place), "{message}");

    // A map that does not fit lists what it tried and the closest names.
    let path = mixamo_file(&dir);
    let out = cli(&["inspect", path.to_str().unwrap(), "--map", "cmu"]);
    assert_eq!(out.status.code(), Some(1));
    let message = String::from_utf8_lossy(&out.stderr);
    assert!(
        message.contains("LeftToe: tried LeftToeBase; closest in the file: mixamorig:LeftToeBase"),
        "{message}"
    );

    // An existing output is kept unless --force.
    let csv = dir.join("out.csv");
    std::fs::write(&csv, "keep me").unwrap();
    let out = cli(&[
        "inspect",
        path.to_str().unwrap(),
        "--positions",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "keep me");

    // Usage errors exit with 2.
    assert_eq!(cli(&["inspect"]).status.code(), Some(2));
    assert_eq!(cli(&["no-such-command"]).status.code(), Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_reader_that_stops_early_is_no_failure() {
    use std::io::{BufRead, BufReader};
    let dir = scratch_dir("pipe");
    // 10,000 frames at 30 fps give 80 kB of contact flags, more than a pipe holds, so the
    // writer meets the closed pipe.
    let path = mixamo_file_of(&dir, 10_000);
    let mut child = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(["inspect", path.to_str().unwrap(), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    // The reader is dropped here, closing the pipe after one line, as `| head -1` does.
    let out = child.wait_with_output().unwrap();
    assert_eq!(first.trim(), "{");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.status.success(), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A clip whose root turns by a quarter turn over a frame and then by 150 degrees in the
/// next (a cut, as between takes) shows that jump, and only that one, with its joint.
#[test]
fn inspect_names_the_frames_where_a_joint_jumps() {
    let dir = scratch_dir("jumps");
    let channels = 6 + 3 * 21;
    let frame = |yaw: f64| {
        let mut values = vec!["0".to_string(); channels];
        values[5] = yaw.to_string();
        values.join(" ") + "\n"
    };
    let path = dir.join("jumps.bvh");
    let body = [0.0, 60.0, -150.0, -150.0].map(frame).concat();
    std::fs::write(&path, MIXAMO_LIKE.replace("Frames: 2", "Frames: 4") + &body).unwrap();
    let out = cli(&["inspect", path.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        report["jumps"],
        serde_json::json!([{ "frame": 2, "joints": ["mixamorig:Hips"] }])
    );
    let out = cli(&["inspect", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("jumps      1 at frame 2 (mixamorig:Hips): a joint turns over 120 degrees"),
        "{text}"
    );
    // The same rig standing still has none, and says nothing of them.
    let still = mixamo_file_of(&dir, 4);
    let out = cli(&["inspect", still.to_str().unwrap(), "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["jumps"], serde_json::json!([]));
    let out = cli(&["inspect", still.to_str().unwrap()]);
    assert!(!String::from_utf8_lossy(&out.stdout).contains("  jumps  "));
    std::fs::remove_dir_all(&dir).unwrap();
}
