//! `mocap eval` as a researcher runs it: the plain scaled copy as every figure's reference,
//! and `--jitter`, which corrupts the source and measures every method against the clean
//! source's baseline too, beside a low-pass filter, the standard answer to noisy capture.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use common::cli_ok;

fn eval(clip: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["eval", clip, "--legs", "1.3", "--arms", "0.8", "--json"];
    args.extend_from_slice(extra);
    serde_json::from_slice(&cli_ok(&args)).unwrap()
}

fn get(report: &serde_json::Value, method: &str, measure: &str) -> f64 {
    report["overall"][method][measure]
        .as_f64()
        .unwrap_or_else(|| panic!("no {method} {measure} in {report}"))
}

#[test]
fn the_copy_is_the_reference_and_jitter_is_measured_against_the_clean_source() {
    let Some(data) = mocap_data::mocap_data(
        "the_copy_is_the_reference_and_jitter_is_measured_against_the_clean_source",
    ) else {
        return;
    };
    let clip = data.join("fixtures/cmu21_walk.bvh");
    let clip = clip.to_str().unwrap();
    let clean = eval(clip, &[]);
    let methods: Vec<&str> = clean["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    assert_eq!(methods, ["copy", "baseline", "refined"]);
    // The copy keeps the bones but lets the feet slide; the baseline plants them.
    assert!(get(&clean, "copy", "bone_error_max_percent") < 1e-6);
    assert!(
        get(&clean, "baseline", "foot_skating_cm_per_s")
            < 0.5 * get(&clean, "copy", "foot_skating_cm_per_s"),
        "{clean}"
    );
    assert!(get(&clean, "copy", "position_error_cm") > 0.1);
    assert!(clean["overall"]["baseline"]["clean_position_error_cm"].is_null());

    let noisy = eval(clip, &["--jitter", "1", "--seed", "3"]);
    assert_eq!(noisy["jitter_cm"], 1.0);
    let methods: Vec<&str> = noisy["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    assert_eq!(methods, ["copy", "baseline", "filtered", "refined"]);
    // The baseline copies the noise: it stands off the clean source's baseline and jerks;
    // the filter takes most of it away.
    let off = get(&noisy, "baseline", "clean_position_error_cm");
    let filtered = get(&noisy, "filtered", "clean_position_error_cm");
    assert!(
        off > 0.5,
        "the jittered baseline is {off} cm from the clean one"
    );
    assert!(filtered < 0.5 * off, "filtered {filtered}, baseline {off}");
    assert!(
        get(&noisy, "baseline", "jerk_cm_per_s3") > 5.0 * get(&clean, "baseline", "jerk_cm_per_s3")
    );
    assert!(
        get(&noisy, "filtered", "jerk_cm_per_s3") < 0.2 * get(&noisy, "baseline", "jerk_cm_per_s3")
    );
    // Seeded: the same seed, the same figures; another seed, other noise.
    assert_eq!(eval(clip, &["--jitter", "1", "--seed", "3"]), noisy);
    let other = eval(clip, &["--jitter", "1", "--seed", "4"]);
    let again = get(&other, "baseline", "clean_position_error_cm");
    assert!((again - off).abs() > 1e-9, "another seed gives other noise");

    // Noise of the same size low-passed at 8 Hz (`--jitter-hz`), as a capture smoothed on
    // the way carries it: it sits where the motion is, so the 6 Hz filter takes less of it,
    // and the baseline's jerk (a third derivative, mostly white noise's) falls the most.
    let smooth = eval(clip, &["--jitter", "1", "--seed", "3", "--jitter-hz", "8"]);
    assert_eq!(smooth["jitter_hz"], 8.0);
    let smooth_off = get(&smooth, "baseline", "clean_position_error_cm");
    let smooth_filtered = get(&smooth, "filtered", "clean_position_error_cm");
    assert!(smooth_off > 0.5, "{smooth}");
    assert!(
        smooth_filtered > 0.6 * smooth_off && smooth_filtered > 1.5 * filtered,
        "filtered {smooth_filtered} against {smooth_off}; white noise filtered {filtered}"
    );
    assert!(
        get(&smooth, "baseline", "jerk_cm_per_s3")
            < 0.2 * get(&noisy, "baseline", "jerk_cm_per_s3")
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args([
            "eval",
            clip,
            "--legs",
            "1.3",
            "--jitter",
            "1",
            "--jitter-hz",
            "30",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--jitter-hz"));
}

/// The `refined` row, the baseline refined with no network: the body's
/// bones, the baseline's path, its joints near the baseline's, its feet stiller and its
/// motion smoother; with `--jitter`, nearer the clean motion than the noisy baseline.
#[test]
fn the_refined_row_keeps_the_baselines_body_and_path_and_is_smoother() {
    let Some(data) =
        mocap_data::mocap_data("the_refined_row_keeps_the_baselines_body_and_path_and_is_smoother")
    else {
        return;
    };
    let clip = data.join("cmu21/content/dance.bvh");
    let clip = clip.to_str().unwrap();
    let report = eval(clip, &[]);
    let refined = |m: &str| get(&report, "refined", m);
    let baseline = |m: &str| get(&report, "baseline", m);
    // Measured: bones 6e-13 %, the path 0.0003 cm a frame off, 0.42 cm from the baseline's
    // joints, skating 1.83 against 3.22 cm/s, jerk 73 k against 127 k cm/s³; with 1 cm of
    // jitter 1.03 cm from the clean baseline against the noisy one's 1.57 (the filter 0.89).
    assert!(refined("bone_error_max_percent") < 1e-6, "{report}");
    assert!(refined("trajectory_error_cm_per_frame") < 0.01, "{report}");
    assert!(refined("position_error_cm") < 0.6, "{report}");
    assert!(
        refined("foot_skating_cm_per_s") < baseline("foot_skating_cm_per_s"),
        "{report}"
    );
    assert!(
        refined("jerk_cm_per_s3") < 0.8 * baseline("jerk_cm_per_s3"),
        "{report}"
    );
    let jittered = eval(clip, &["--jitter", "1"]);
    let clean = |m: &str| get(&jittered, m, "clean_position_error_cm");
    assert!(clean("refined") < 0.7 * clean("baseline"), "{jittered}");
}
