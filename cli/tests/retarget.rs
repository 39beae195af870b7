//! `cli retarget` as an animator runs it: real clips onto other bodies, read back and checked.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::process::Command;

use common::check_output;
use mocap_skeleton::{Body, MappedClip, Ratios};

fn retarget(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cli"))
        .arg("retarget")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn retargeted_clips_have_the_target_body_and_planted_feet() {
    let Some(data) = mocap_data::mocap_data("retargeted_clips_have_the_target_body_and_planted_feet") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-retarget-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases: [(&str, &[&str], Ratios); 3] = [
        (
            "cmu21/content/walk.bvh",
            &["--legs", "1.3", "--arms", "0.8", "--spine", "1.1"],
            [0.8, 0.8, 1.3, 1.3, 1.1],
        ),
        (
            "fixtures/bandai22_walk_happy_002.bvh",
            &["--legs", "0.8"],
            [1.0, 1.0, 0.8, 0.8, 1.0],
        ),
        (
            "cmu31/pfnn_holden/LocomotionFlat04_000.bvh",
            &[
                "--right-arm",
                "1.5",
                "--left-leg",
                "0.9",
                "--right-leg",
                "1.2",
            ],
            [1.5, 1.0, 1.2, 0.9, 1.0],
        ),
    ];
    for (clip, flags, ratios) in cases {
        let source = data.join(clip);
        let out = dir.join("out.bvh");
        let mut args = vec![
            source.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
            "--force",
        ];
        args.extend_from_slice(flags);
        let result = retarget(&args);
        assert!(
            result.status.success(),
            "{clip}: {}",
            String::from_utf8_lossy(&result.stderr)
        );
        let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
        check_output(&source, &out, &ratios);
        // Feet in contact slide less than in a plain scaled copy, and stay above the floor.
        let over = report["contact_steps_over_0.5_cm"].as_u64().unwrap();
        let copy_over = report["plain_copy_contact_steps_over_0.5_cm"]
            .as_u64()
            .unwrap();
        assert!(
            over < copy_over,
            "{clip}: {over} slides against {copy_over} in a plain copy"
        );
        assert!(
            report["deepest_under_floor_cm"].as_f64().unwrap() < 0.1,
            "{clip}: {report}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_target_rig_gives_the_body() {
    let Some(data) = mocap_data::mocap_data("a_target_rig_gives_the_body") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-retarget-rig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let source = data.join("cmu21/content/walk.bvh");
    let rig = data.join("fixtures/bandai22_run_normal_040.bvh");
    let out = dir.join("as-bandai.bvh");
    let result = retarget(&[
        source.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--target",
        rig.to_str().unwrap(),
    ]);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let target = MappedClip::read(&rig, None).unwrap();
    let ratios = Body::measure_median(&target.positions_60fps()).ratios_to(&Body::reference());
    check_output(&source, &out, &ratios);
    // The output is not replaced unasked.
    let again = retarget(&[
        source.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--legs",
        "1.2",
    ]);
    assert_eq!(again.status.code(), Some(1));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_body_must_be_given_once() {
    let out = std::env::temp_dir().join(format!("mocap-cli-none-{}.bvh", std::process::id()));
    let none = retarget(&["clip.bvh", "--out", out.to_str().unwrap()]);
    assert_eq!(none.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&none.stderr).contains("--arms"));
    let both = retarget(&[
        "clip.bvh",
        "--out",
        out.to_str().unwrap(),
        "--legs",
        "1.2",
        "--target",
        "rig.bvh",
    ]);
    assert_eq!(both.status.code(), Some(2));
    let bad = retarget(&["clip.bvh", "--out", out.to_str().unwrap(), "--legs", "0"]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("positive"));
}
