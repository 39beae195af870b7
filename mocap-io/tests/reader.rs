//! The reader on the spellings real files use, and on broken files: each error says where.
// Exact equality is the point here: the reader must give back the very values written.
#![allow(clippy::float_cmp)]

use mocap_io::{Bvh, BvhError, Channel, Problem};

// The fuzz target's seeds start from this test's file: one copy of it serves both.
#[allow(dead_code)]
#[path = "../fuzz/seeds.rs"]
mod seeds;
use seeds::SMALL;

fn small() -> Bvh {
    Bvh::parse(SMALL).unwrap()
}

fn problem(text: &str) -> (usize, usize, Problem) {
    match Bvh::parse(text) {
        Err(BvhError::Syntax {
            line,
            column,
            problem,
            ..
        }) => (line, column, problem),
        other => panic!("expected a syntax error, got {other:?}"),
    }
}

#[test]
fn reads_hierarchy_and_values() {
    let bvh = small();
    assert_eq!(bvh.joints().len(), 3);
    assert_eq!(bvh.joints()[1].parent, Some(0));
    assert_eq!(bvh.joints()[2].parent, Some(0));
    assert_eq!(bvh.joints()[1].end_site, Some([0.0, -40.0, 0.0]));
    assert_eq!(bvh.joints()[2].end_site, None);
    assert_eq!(bvh.channel_count(), 12);
    assert_eq!(bvh.channel_start(2), 9);
    assert_eq!(bvh.frame(1)[11], -12.0);
    assert_eq!(bvh.joint_values(0, 1), &[7.0, 8.0, 9.0]);
    assert!((bvh.fps() - 60.0).abs() < 1e-3);
}

#[test]
fn line_ends_tabs_and_bom_do_not_matter() {
    let expected = small();
    let crlf = SMALL.replace('\n', "\r\n");
    let cr = SMALL.replace('\n', "\r");
    let spaces = SMALL.replace('\t', "    ");
    let bom = format!("\u{feff}{SMALL}");
    for text in [crlf, cr, spaces, bom.clone()] {
        assert_eq!(Bvh::parse(&text).unwrap(), expected);
    }
    assert_eq!(Bvh::from_bytes(bom.as_bytes()).unwrap(), expected);
}

#[test]
fn keywords_in_any_case_and_header_spellings() {
    let expected = small();
    let variants = [
        SMALL.replace("End Site", "End site"),
        SMALL.replace("End Site", "end site"),
        SMALL
            .replace("HIERARCHY", "hierarchy")
            .replace("OFFSET", "Offset"),
        SMALL.replace("Frame Time:", "FrameTime:"),
        SMALL.replace("Frame Time: ", "Frame Time:"),
        SMALL.replace("Frame Time:", "Frame Time :"),
        SMALL.replace("Frames: 2", "Frames:2"),
        SMALL.replace("Frames: 2", "frames:\t2"),
        SMALL
            .replace("MOTION", "motion")
            .replace("CHANNELS", "channels"),
        SMALL.replace("Zrotation", "zrotation"),
    ];
    for text in &variants {
        assert_eq!(&Bvh::parse(text).unwrap(), &expected, "{text}");
    }
}

#[test]
fn names_keep_spaces_and_colons_and_braces_may_share_lines() {
    let text = SMALL
        .replace("ROOT Hips\n{", "ROOT mixamorig:Hips {")
        .replace("JOINT LeftUpLeg", "JOINT Left Up Leg")
        .replace("End Site\n\t\t{", "End Site {");
    let bvh = Bvh::parse(&text).unwrap();
    assert_eq!(bvh.joints()[0].name, "mixamorig:Hips");
    assert_eq!(bvh.joints()[1].name, "Left Up Leg");
    assert_eq!(bvh.joints()[1].end_site, Some([0.0, -40.0, 0.0]));
}

#[test]
fn any_channel_order_and_count() {
    let text = SMALL
        .replace(
            "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
            "CHANNELS 6 Yrotation Xrotation Zrotation Zposition Xposition Yposition",
        )
        .replace(
            "CHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd",
            "CHANNELS 3 Xposition Yposition Zposition\n\t\tEnd",
        )
        .replace(
            "CHANNELS 3 Zrotation Xrotation Yrotation\n\t}",
            "CHANNELS 2 Xrotation Zrotation\n\t}",
        )
        .replace("10 11 12\n", "10 11\n")
        .replace("-10 -11 -12", "-10 -11");
    let bvh = Bvh::parse(&text).unwrap();
    assert_eq!(bvh.joints()[0].channels[0], Channel::Yrotation);
    assert_eq!(bvh.joints()[1].channels[2], Channel::Zposition);
    assert_eq!(
        bvh.joints()[2].channels,
        vec![Channel::Xrotation, Channel::Zrotation]
    );
    assert_eq!(bvh.channel_count(), 11);
}

#[test]
fn zero_frames_and_exponents() {
    let text = SMALL
        .replace("Frames: 2", "Frames: 0")
        .split("Frame Time: 0.0166667\n")
        .next()
        .unwrap()
        .to_string()
        + "Frame Time: 8.333333e-3\n";
    let bvh = Bvh::parse(&text).unwrap();
    assert_eq!(bvh.frame_count(), 0);
    assert!((bvh.frame_time() - 8.333333e-3).abs() < 1e-15);
}

#[test]
fn errors_say_where_and_what() {
    let cases: Vec<(String, usize, usize, Problem)> = vec![
        (
            SMALL.replace("7 8 9", "7 eight 9"),
            24,
            15,
            Problem::NotANumber("eight".into()),
        ),
        (
            SMALL.replace("7 8 9", "7 nan 9"),
            24,
            15,
            Problem::NotFinite("nan".into()),
        ),
        (
            SMALL.replace("7 8 9", "7 inf 9"),
            24,
            15,
            Problem::NotFinite("inf".into()),
        ),
        (
            SMALL.replace(" 12\n", "\n"),
            24,
            1,
            Problem::ValueCount {
                frame: 0,
                expected: 12,
                found: 11,
            },
        ),
        (
            SMALL.replace(" 12\n", " 12 13\n"),
            24,
            1,
            Problem::ValueCount {
                frame: 0,
                expected: 12,
                found: 13,
            },
        ),
        (
            SMALL.replace("Frames: 2", "Frames: 3"),
            22,
            9,
            Problem::FrameCount {
                declared: 3,
                found: 2,
            },
        ),
        (
            SMALL.replace("Frames: 2", "Frames: 1"),
            25,
            1,
            Problem::FrameCount {
                declared: 1,
                found: 2,
            },
        ),
        (
            SMALL.replace("JOINT Spine", "JOINT LeftUpLeg"),
            15,
            8,
            Problem::DuplicateName("LeftUpLeg".into()),
        ),
        (
            SMALL.replace("JOINT Spine", "JOINT "),
            15,
            8,
            Problem::EmptyName,
        ),
        (
            SMALL.replace("JOINT Spine", "JOINT Spine{{"),
            15,
            8,
            Problem::Expected {
                expected: "a joint name and one `{`",
                found: "Spine{{".into(),
            },
        ),
        (
            SMALL.replace("OFFSET 0 10 0", "OFSET 0 10 0"),
            17,
            3,
            Problem::UnknownKeyword("OFSET".into()),
        ),
        (
            SMALL.replace(
                "Xrotation Yrotation\n\t\tEnd",
                "Xrotation Wrotation\n\t\tEnd",
            ),
            9,
            34,
            Problem::UnknownChannel("Wrotation".into()),
        ),
        (
            SMALL.replace(
                "CHANNELS 3 Zrotation Xrotation Yrotation\n\t}",
                "CHANNELS x\n\t}",
            ),
            18,
            12,
            Problem::NotACount("x".into()),
        ),
        (
            SMALL.replace("Frame Time: 0.0166667", "Frame Time: 0"),
            23,
            13,
            Problem::BadFrameTime("0".into()),
        ),
        (
            SMALL.replace("\t\tOFFSET 0 10 0\n", ""),
            18,
            2,
            Problem::MissingOffset("Spine".into()),
        ),
        (
            SMALL.replace("HIERARCHY\n", ""),
            1,
            1,
            Problem::Expected {
                expected: "HIERARCHY",
                found: "ROOT".into(),
            },
        ),
        (
            SMALL.replace("Frames: 2", "Frame: 2"),
            22,
            1,
            Problem::Expected {
                expected: "`Frames: <count>`",
                found: "Frame: 2".into(),
            },
        ),
    ];
    for (text, line, column, expected) in cases {
        let found = problem(&text);
        assert_eq!(found, (line, column, expected.clone()), "{expected:?}");
    }
}

#[test]
fn truncated_files_are_errors_at_every_cut() {
    // Every prefix that ends before the last value is an error. (A cut inside the last value
    // leaves a shorter number, which no reader can tell from a file that ends there.)
    let last_value = SMALL.trim_end().rfind(' ').unwrap() + 1;
    for cut in 0..last_value {
        assert!(
            Bvh::parse(&SMALL[..cut]).is_err(),
            "accepted a file cut at byte {cut}"
        );
    }
}

#[test]
fn not_utf8_is_an_error_with_its_line() {
    let mut bytes = SMALL.as_bytes().to_vec();
    let at = SMALL.find("Spine").unwrap();
    bytes[at] = 0xff;
    let error = Bvh::from_bytes(&bytes).unwrap_err();
    assert_eq!(error.line(), Some(15));
    assert!(matches!(
        error,
        BvhError::Syntax {
            problem: Problem::NotText,
            column: 8,
            ..
        }
    ));
}

#[test]
fn file_errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("mocap-io-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.bvh");
    std::fs::write(&path, SMALL.replace("7 8 9", "7 8 x")).unwrap();
    let message = Bvh::read_file(&path).unwrap_err().to_string();
    assert_eq!(
        message,
        format!("{}:24:17: `x` is not a number", path.display())
    );
    let missing = Bvh::read_file(dir.join("missing.bvh")).unwrap_err();
    assert!(matches!(missing, BvhError::Io { .. }));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn writes_atomically_and_reads_back() {
    let dir = std::env::temp_dir().join(format!("mocap-io-write-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("out.bvh");
    let bvh = small();
    bvh.write_file(&path).unwrap();
    assert_eq!(Bvh::read_file(&path).unwrap(), bvh);
    // Only the file itself remains: the temporary name was renamed away.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("out.bvh")]);
    // A write into a folder that does not exist fails and leaves nothing behind.
    assert!(bvh.write_file(dir.join("no/such/folder.bvh")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn new_checks_invariants() {
    let bvh = small();
    let mut joints = bvh.joints().to_vec();
    assert!(Bvh::new(joints.clone(), 0.01, bvh.values().to_vec()).is_ok());
    assert!(Bvh::new(joints.clone(), 0.0, vec![]).is_err());
    assert!(Bvh::new(joints.clone(), 0.01, vec![1.0; 13]).is_err());
    assert!(Bvh::new(joints.clone(), 0.01, vec![f64::NAN; 12]).is_err());
    for bad_name in ["", " Spine", "Spine ", "Spi\nne", "Spine{"] {
        let mut renamed = joints.clone();
        renamed[2].name = bad_name.to_string();
        assert!(Bvh::new(renamed, 0.01, vec![]).is_err(), "{bad_name:?}");
    }
    joints[2].parent = Some(1);
    // Spine under LeftUpLeg is still depth-first (LeftUpLeg is open), so this is valid...
    assert!(Bvh::new(joints.clone(), 0.01, vec![]).is_ok());
    // ...but a parent listed after its child is not.
    joints[1].parent = Some(2);
    assert!(Bvh::new(joints, 0.01, vec![]).is_err());
}
