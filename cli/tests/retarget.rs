//! `mocap retarget` as an animator runs it: real clips onto other bodies, read back and checked.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::Path;
use std::process::Command;

use common::{FeetInFile, check_output, check_output_on};
use mocap_skeleton::{Body, MappedClip, Ratios, body_positions};

fn retarget(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mocap"))
        .arg("retarget")
        .args(args)
        .output()
        .unwrap()
}

/// `retarget source --out out --json --force` and `flags`: its report; fails the test if it
/// fails.
fn retarget_report(source: &Path, out: &Path, flags: &[&str]) -> serde_json::Value {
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
        "{} {flags:?}: {}",
        source.display(),
        String::from_utf8_lossy(&result.stderr)
    );
    serde_json::from_slice(&result.stdout).unwrap()
}

/// `retarget source --out bad --legs 1.3` and `flags` must fail, say `message` and write
/// nothing.
fn assert_refused(source: &Path, bad: &Path, flags: &[&str], message: &str) {
    let args = [
        &[
            source.to_str().unwrap(),
            "--out",
            bad.to_str().unwrap(),
            "--legs",
            "1.3",
        ][..],
        flags,
    ]
    .concat();
    let refused = retarget(&args);
    assert!(!refused.status.success(), "{flags:?}");
    let error = String::from_utf8_lossy(&refused.stderr);
    assert!(error.contains(message), "{flags:?}: {error}");
    assert!(!bad.exists(), "{flags:?} wrote a file");
}

#[test]
fn retargeted_clips_have_the_target_body_and_planted_feet() {
    let Some(data) =
        mocap_data::mocap_data("retargeted_clips_have_the_target_body_and_planted_feet")
    else {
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
        let report = retarget_report(&source, &out, flags);
        check_output(&source, &out, &ratios);
        // Feet measured in the file written, at the source's contacts (Holden's rule on the
        // source normalized to the reference body, 60 fps, as the command plants them), against
        // a plain scaled copy: the normalized rotations on the target body, nothing planted.
        let mapped = MappedClip::read(&source, None).unwrap();
        let baseline =
            mocap_dataset::retarget_baseline(&mapped.motion, &mapped.map, &ratios).unwrap();
        let feet = FeetInFile::measure_file(&out, &baseline.contacts);
        let (_, copy) =
            mocap_dataset::copy_to_body(&baseline.normalized.motion, &Body::reference(), &ratios);
        let copied = FeetInFile::measure(&body_positions(&copy), 60.0, &baseline.contacts);
        eprintln!("{clip}: in the file {feet:?}; a plain copy {copied:?}");
        assert!(
            feet.over_half_cm * 10 <= copied.over_half_cm,
            "{clip}: {feet:?} against a plain copy's {copied:?}"
        );
        assert!(feet.deepest < 0.1, "{clip}: {feet:?}");
        if (ratios[2] - ratios[3]).abs() < 1e-12 {
            // Legs of one length hold every contact (unequal legs travel by their mean, so
            // the shorter one's foot must slide: ARCHITECTURE.md, augment).
            assert!(feet.worst_step < 0.5, "{clip}: {feet:?}");
        }
        // The report (measured at 60 fps before the file's rate) says no less than the file.
        let reported = report["contact_steps_over_0.5_cm"].as_u64().unwrap();
        assert!(
            feet.over_half_cm as u64 <= reported,
            "{clip}: reported {reported}, {feet:?}"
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
    // Every bone the rig's own length (the median over its frames), not only its groups'.
    let target = MappedClip::read(&rig, None).unwrap();
    check_output_on(
        &source,
        &out,
        &Body::measure_median(&target.positions_60fps()),
    );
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

/// `--jitter`: the same seed gives the same file, another seed another; the noise lands on
/// the output at about its size, and every bone keeps the body's length.
#[test]
fn a_jittered_source_is_seeded_and_keeps_the_body() {
    let Some(data) = mocap_data::mocap_data("a_jittered_source_is_seeded_and_keeps_the_body")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-jitter-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let source = data.join("cmu21/content/walk.bvh");
    let run = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let report = retarget_report(&source, &out, &[&["--legs", "1.3"], extra].concat());
        (out, report)
    };
    let (clean, _) = run("clean.bvh", &[]);
    let (a, report) = run("a.bvh", &["--jitter", "1", "--seed", "3"]);
    let (again, _) = run("again.bvh", &["--jitter", "1", "--seed", "3"]);
    let (other, _) = run("other.bvh", &["--jitter", "1", "--seed", "4"]);
    assert_eq!(report["jitter_cm"], 1.0, "{report}");
    let read = |path: &Path| std::fs::read_to_string(path).unwrap();
    assert_eq!(read(&a), read(&again), "the same seed, the same noise");
    assert_ne!(read(&a), read(&other), "another seed, other noise");
    check_output(&source, &a, &[1.0, 1.0, 1.3, 1.3, 1.0]);
    let positions = |path: &Path| {
        let bvh = mocap_io::Bvh::read_file(path).unwrap();
        mocap_skeleton::Motion::from_bvh(&bvh, 1.0)
            .unwrap()
            .world_positions()
    };
    let quiet = positions(&clean);
    assert_eq!(positions(&a).len(), quiet.len());
    // The mean distance of a written file's joints from the clean output's.
    let from_clean = |path: &Path| {
        let (sum, count) = positions(path)
            .iter()
            .zip(&quiet)
            .flat_map(|(f, g)| f.iter().zip(g).map(|(p, q)| (p - q).norm()))
            .fold((0.0, 0usize), |(s, n), d| (s + d, n + 1));
        sum / count as f64
    };
    let mean = from_clean(&a);
    assert!(
        (0.2..3.0).contains(&mean),
        "1 cm of jitter moved the output's joints {mean} cm on average"
    );
    // `--low-pass 6` (eval's filtered baseline) takes the same noise off: the output stands
    // nearer the clean one than the jittered one does (measured: 0.56 against 1.30 cm; eval
    // on 13 CMU clips, arms 0.8 / legs 1.3: 0.64 against 1.26).
    let (filtered, report) = run(
        "filtered.bvh",
        &["--jitter", "1", "--seed", "3", "--low-pass", "6"],
    );
    assert_eq!(report["low_pass_hz"], 6.0, "{report}");
    check_output(&source, &filtered, &[1.0, 1.0, 1.3, 1.3, 1.0]);
    let smoothed = from_clean(&filtered);
    assert!(
        smoothed < 0.7 * mean,
        "low-passed: {smoothed} cm from the clean output, jittered: {mean}"
    );
    // A value the flag cannot take is refused, and the error names the flag.
    let bad = dir.join("bad.bvh");
    for (flag, message) in [
        ("--jitter=-1", "--jitter must be"),
        ("--low-pass=30", "--low-pass must be"),
    ] {
        assert_refused(&source, &bad, &[flag], message);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The mean magnitude of the third difference of every joint's path (cm a frame³): jerk up
/// to the frame rate's cube, enough to compare two files of one rate.
fn jerk_per_frame(positions: &[Vec<mocap_skeleton::nalgebra::Vector3<f64>>]) -> f64 {
    let (sum, count) = positions
        .windows(4)
        .flat_map(|w| {
            (0..w[0].len()).map(move |j| (w[3][j] - 3.0 * w[2][j] + 3.0 * w[1][j] - w[0][j]).norm())
        })
        .fold((0.0, 0usize), |(s, n), d| (s + d, n + 1));
    sum / count.max(1) as f64
}

#[test]
fn the_refined_baseline_keeps_the_body_and_the_feet_and_moves_smoother() {
    let Some(data) = mocap_data::mocap_data(
        "the_refined_baseline_keeps_the_body_and_the_feet_and_moves_smoother",
    ) else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-refine-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ratios = [0.8, 0.8, 1.3, 1.3, 1.0];
    let flags = ["--arms", "0.8", "--legs", "1.3"];
    for clip in [
        "cmu21/content/walk.bvh",
        "cmu21/content/dance.bvh",
        "fixtures/bandai22_walk_happy_002.bvh",
    ] {
        let source = data.join(clip);
        let (base, refined) = (dir.join("base.bvh"), dir.join("refined.bvh"));
        retarget_report(
            &source,
            &base,
            &[&flags[..], &["--method", "baseline"]].concat(),
        );
        let report = retarget_report(
            &source,
            &refined,
            &[&flags[..], &["--method", "refined-baseline"]].concat(),
        );
        assert_eq!(report["refine_hz"], 12.0, "{report}");
        assert!(
            report["method"].as_str().unwrap().contains("refined"),
            "{report}"
        );
        check_output(&source, &refined, &ratios);
        let positions = |path: &Path| {
            let bvh = mocap_io::Bvh::read_file(path).unwrap();
            mocap_skeleton::Motion::from_bvh(&bvh, 1.0)
                .unwrap()
                .world_positions()
        };
        let (a, b) = (positions(&base), positions(&refined));
        let (sum, count) = a
            .iter()
            .zip(&b)
            .flat_map(|(f, g)| f.iter().zip(g).map(|(p, q)| (p - q).norm()))
            .fold((0.0, 0usize), |(s, n), d| (s + d, n + 1));
        let apart = sum / count as f64;
        let (jerk_base, jerk_refined) = (jerk_per_frame(&a), jerk_per_frame(&b));
        let mapped = MappedClip::read(&source, None).unwrap();
        let baseline =
            mocap_dataset::retarget_baseline(&mapped.motion, &mapped.map, &ratios).unwrap();
        let (feet_base, feet_refined) = (
            FeetInFile::measure_file(&base, &baseline.contacts),
            FeetInFile::measure_file(&refined, &baseline.contacts),
        );
        eprintln!(
            "{clip}: {apart:.3} cm from the baseline's joints, jerk {jerk_refined:.4} against {jerk_base:.4}; feet {feet_refined:?} against {feet_base:?}"
        );
        // Measured: 0.38-0.59 cm apart; jerk 0.86 (walk) and 0.61 (dance) of the baseline's
        // at 60 fps, 0.98 at the Bandai clip's 30 fps, where 12 Hz is near the file's
        // highest frequency; no contact step over 0.5 cm, nothing under the floor.
        assert!(apart < 1.0, "{clip}: {apart} cm from the baseline's joints");
        assert!(
            jerk_refined < jerk_base,
            "{clip}: jerk {jerk_refined} against {jerk_base}"
        );
        if mapped.motion.fps() >= 60.0 {
            assert!(
                jerk_refined < 0.9 * jerk_base,
                "{clip}: {jerk_refined} against {jerk_base}"
            );
        }
        assert!(feet_refined.deepest < 0.1, "{clip}: {feet_refined:?}");
        assert!(
            feet_refined.over_half_cm <= feet_base.over_half_cm,
            "{clip}: {feet_refined:?} against the baseline's {feet_base:?}"
        );
    }
    // A cutoff the config cannot take is refused, naming the field and the file, and so is
    // a method whose model is missing.
    let source = data.join("cmu21/content/walk.bvh");
    let bad = dir.join("bad.bvh");
    let config = dir.join("bad.toml");
    std::fs::write(&config, "refine_hz = 30.0\n").unwrap();
    let config = config.to_str().unwrap();
    for (flags, message) in [
        (
            &["--method", "refined-baseline", "--config", config][..],
            "refine_hz must be",
        ),
        (&["--method", "paper"][..], "--method paper needs --model"),
    ] {
        assert_refused(&source, &bad, flags, message);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--print-config` prints every field a run uses: a method's preset, and a config file's
/// fields over it; what it prints reads back as the same run.
#[test]
fn print_config_shows_the_presets_and_a_file_laid_over_them() {
    use mocap_pipeline::{Method, RetargetConfig};
    let printed = |args: &[&str]| {
        let out = retarget(&[&["--print-config"][..], args].concat());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    assert_eq!(printed(&[]), RetargetConfig::default().to_toml());
    assert_eq!(
        printed(&["--method", "paper"]),
        RetargetConfig::paper().to_toml()
    );
    let dir = std::env::temp_dir().join(format!("mocap-cli-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.toml");
    std::fs::write(&file, "method = \"refined-baseline\"\nrefine_hz = 6.0\n").unwrap();
    let file = file.to_str().unwrap();
    let text = printed(&["--config", file, "--iterations", "5"]);
    let config = RetargetConfig::from_toml(&text, "printed", None, Method::default()).unwrap();
    let mut expected = RetargetConfig::with_method(Method::RefinedBaseline);
    expected.refine_hz = 6.0;
    expected.optimizer.iterations = 5;
    assert_eq!(config, expected);
    // A misspelt field is refused, naming it.
    std::fs::write(dir.join("bad.toml"), "[output]\nposture = 2.0\n").unwrap();
    let bad = retarget(&[
        "--print-config",
        "--config",
        dir.join("bad.toml").to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("posture"));
    std::fs::remove_dir_all(&dir).unwrap();
}
