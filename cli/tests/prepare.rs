//! `mocap prepare` as a user runs it: a dataset from real clips, a bad clip skipped and
//! reported, outputs never replaced unasked.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::process::Command;

#[test]
fn prepare_writes_a_dataset_and_reports_what_it_skipped() {
    let Some(data) = mocap_data::mocap_data("prepare_writes_a_dataset_and_reports_what_it_skipped")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-prepare-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let broken = dir.join("broken.bvh");
    std::fs::write(&broken, "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n").unwrap();
    let out = dir.join("dataset");
    let sheet = dir.join("sheet.png");
    let args = |force: bool| {
        let mut a = vec![
            data.join("cmu21/content/kick.bvh").display().to_string(),
            data.join("cmu21/content/swim.bvh").display().to_string(),
            data.join("fixtures/cmu21_walk.bvh").display().to_string(),
            broken.display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--contact-sheet".into(),
            sheet.display().to_string(),
            "--json".into(),
        ];
        if force {
            a.push("--force".into());
        }
        a
    };
    let run = |force: bool| {
        Command::new(env!("CARGO_BIN_EXE_mocap"))
            .arg("prepare")
            .args(args(force))
            .output()
            .unwrap()
    };
    let first = run(false);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&first.stdout).unwrap();
    // kick: 296 frames at 60 fps, one window; swim: 419, two; walk is too short; one is broken.
    assert_eq!(report["clips_read"], 4);
    assert_eq!(report["clips_written"], 2);
    assert_eq!(report["rows"], 3 * 27);
    // Every body's feet stay on or above the floor; contact steps are counted.
    assert!(
        report["feet"]["deepest_under_floor_cm"].as_f64().unwrap() < 0.1,
        "{report}"
    );
    assert!(
        report["feet"]["contact_steps"].as_u64().unwrap() > 1000,
        "{report}"
    );
    let skipped = report["clips_skipped"].as_array().unwrap();
    assert_eq!(skipped.len(), 2);
    let reasons: Vec<&str> = skipped.iter().map(|s| s["why"].as_str().unwrap()).collect();
    assert!(
        reasons.iter().any(|r| r.contains("shorter than a window")),
        "{reasons:?}"
    );
    assert!(
        reasons
            .iter()
            .any(|r| r.contains("broken.bvh:4:14") && r.contains("`zero` is not a number")),
        "{reasons:?}"
    );
    for file in [
        "X.npy",
        "Y.npy",
        "Z.npy",
        "F.npy",
        "split.npy",
        "X_mean.npy",
        "Y_std.npy",
        "manifest.json",
    ] {
        assert!(out.join(file).exists(), "no {file}");
    }
    assert_eq!(&std::fs::read(&sheet).unwrap()[..8], b"\x89PNG\r\n\x1a\n");

    // An existing dataset is kept unless --force.
    let again = run(false);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let forced = run(true);
    assert!(
        forced.status.success(),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
    // No temporary folder is left beside the dataset.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn prepare_without_an_output_is_a_usage_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(["prepare", "clip.bvh"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn prepare_with_nothing_usable_fails_and_writes_nothing() {
    let dir = std::env::temp_dir().join(format!("mocap-cli-prepare-none-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let broken = dir.join("broken.bvh");
    std::fs::write(&broken, "not a bvh").unwrap();
    let out = dir.join("dataset");
    let result = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args([
            "prepare",
            broken.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(result.status.code(), Some(1));
    let message = String::from_utf8_lossy(&result.stderr);
    assert!(
        message.contains("no clip could be prepared") && message.contains("broken.bvh:1:1"),
        "{message}"
    );
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, vec![std::ffi::OsString::from("broken.bvh")]);
    std::fs::remove_dir_all(&dir).unwrap();
}
