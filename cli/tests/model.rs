//! The network's path end to end on real clips: `prepare` three CMU style walks, `train` a
//! small network on them, `retarget --model` and `eval --model` a held-out clip, `train
//! --resume`. The outputs are read back and checked; the kinematic optimizer must lower its
//! objective (what its solver guarantees) and the network's bone-length error (which held
//! with a wide margin for every seed tried), and eval's distance to the baseline must be the
//! distance between the files `retarget` writes with and without the model.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use common::{check_output, cli_ok};
use mocap_skeleton::{JOINT_COUNT, MappedClip, symmetric_ratios};

/// The loss curve's first line, as `train` writes it.
fn csv_header() -> String {
    [
        "epoch",
        "step",
        "train_loss",
        "train_reconstruction",
        "train_smoothness",
        "validation_loss",
        "validation_reconstruction",
        "validation_smoothness",
        "seconds",
        "validation_held_out_loss",
        "validation_other_loss",
    ]
    .join(",")
}

/// Validation in its two groups: the clips of an action held out whole (`prepare
/// --hold-out`) and the random validation clips of the actions trained on. Each has its
/// column in the loss curve and its entry in the report, and the validation loss is their
/// mean weighted by windows.
#[test]
fn train_reports_validation_on_held_out_actions_apart() {
    let Some(data) = mocap_data::mocap_data("train_reports_validation_on_held_out_actions_apart")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-groups-{}", std::process::id()));
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let style = data.join("cmu21/style");
    let clips: Vec<String> = ["HAPPY", "SNEAKY", "DEPRESSED", "ZOMBIE", "STRUTTING-1"]
        .iter()
        .map(|c| style.join(format!("{c}.bvh")).to_str().unwrap().to_string())
        .collect();
    let dataset = path("dataset");
    let mut prepare: Vec<&str> = vec!["prepare"];
    prepare.extend(clips.iter().map(String::as_str));
    prepare.extend([
        "--out",
        &dataset,
        "--hold-out",
        "ZOMBIE",
        "--validation",
        "0.5",
    ]);
    cli_ok(&prepare);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("dataset/manifest.json")).unwrap()).unwrap();
    let windows = manifest["windows"].as_array().unwrap();
    let count = |f: &dyn Fn(&serde_json::Value) -> bool| windows.iter().filter(|w| f(w)).count();
    let held_out = count(&|w| w["held_out"] == true);
    let other = count(&|w| w["split"] == "validation" && w["held_out"] == false);
    assert!(held_out > 0, "{manifest}");
    // Every held-out row is ZOMBIE's and in validation.
    assert_eq!(
        held_out,
        count(&|w| w["clip"].as_str().unwrap().contains("ZOMBIE") && w["split"] == "validation")
    );
    let report: serde_json::Value = serde_json::from_slice(&cli_ok(&[
        "train",
        &path("dataset"),
        "--out",
        &path("model.safetensors"),
        "--widths",
        "4,4,4",
        "--batch",
        "8",
        "--epochs",
        "1",
        "--json",
    ]))
    .unwrap();
    assert_eq!(
        report["validation_held_out"]["windows"], held_out,
        "{report}"
    );
    assert_eq!(report["validation_other"]["windows"], other, "{report}");
    let csv = std::fs::read_to_string(dir.join("model.safetensors.loss.csv")).unwrap();
    assert!(csv.starts_with(&csv_header()), "{csv}");
    let line: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let held_out_loss: f64 = line[9].parse().unwrap();
    assert!(held_out_loss > 0.0, "{csv}");
    let other_loss: f64 = if other > 0 {
        line[10].parse().unwrap()
    } else {
        assert_eq!(line[10], "", "{csv}");
        0.0
    };
    let pooled: f64 = line[5].parse().unwrap();
    let weighted =
        (held_out as f64 * held_out_loss + other as f64 * other_loss) / (held_out + other) as f64;
    assert!(
        (pooled - weighted).abs() <= 1e-5 * weighted.abs().max(1.0),
        "pooled {pooled} against {weighted} ({csv})"
    );

    // --leave-out takes two clips out of training and validation alike; the held-out action
    // stays. A text no clip has is refused.
    let left = |w: &serde_json::Value| {
        let clip = w["clip"].as_str().unwrap();
        clip.contains("HAPPY") || clip.contains("SNEAKY")
    };
    let training_left = count(&|w| w["split"] == "training" && !left(w));
    let other_left = count(&|w| w["split"] == "validation" && w["held_out"] == false && !left(w));
    assert!(
        training_left < count(&|w| w["split"] == "training"),
        "{manifest}"
    );
    let train_leaving = |texts: &[&str]| {
        let mut args = vec![
            "train".to_string(),
            path("dataset"),
            "--out".into(),
            path("left.safetensors"),
            "--widths".into(),
            "4,4,4".into(),
            "--epochs".into(),
            "1".into(),
            "--force".into(),
            "--json".into(),
        ];
        for text in texts {
            args.extend(["--leave-out".to_string(), text.to_string()]);
        }
        std::process::Command::new(env!("CARGO_BIN_EXE_mocap"))
            .args(&args)
            .output()
            .unwrap()
    };
    let out = train_leaving(&["HAPPY", "SNEAKY"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["training_windows"], training_left, "{report}");
    assert_eq!(
        report["validation_other"]["windows"], other_left,
        "{report}"
    );
    assert_eq!(
        report["validation_held_out"]["windows"], held_out,
        "{report}"
    );
    assert_eq!(report["left_out"], serde_json::json!(["HAPPY", "SNEAKY"]));
    let out = train_leaving(&["HAPPY", "NO-SUCH-ACTION"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("\"NO-SUCH-ACTION\": no clip"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn prepare_train_retarget_and_eval_with_a_small_network() {
    let Some(data) = mocap_data::mocap_data("prepare_train_retarget_and_eval_with_a_small_network")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-model-{}", std::process::id()));
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let style = data.join("cmu21/style");
    let clip = |name: &str| style.join(name).to_str().unwrap().to_string();
    cli_ok(&[
        "prepare",
        &clip("HAPPY.bvh"),
        &clip("SNEAKY.bvh"),
        &clip("DEPRESSED.bvh"),
        "--out",
        &path("dataset"),
        "--validation",
        "0",
    ]);
    let train = [
        "train",
        &path("dataset"),
        "--out",
        &path("model.safetensors"),
        "--widths",
        "16,32,64",
        "--batch",
        "8",
        "--lr",
        "1e-3",
        "--seed",
        "0",
    ];
    cli_ok(&[&train[..], &["--epochs", "5"]].concat());
    let csv = std::fs::read_to_string(dir.join("model.safetensors.loss.csv")).unwrap();
    let losses: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    assert_eq!(losses.len(), 5);
    assert!(
        losses[4] < 0.8 * losses[0],
        "training did not lower the loss: {losses:?}"
    );

    // Resuming runs the epochs still missing and appends to the curve.
    let resume_to = |epochs: &str| {
        cli_ok(&[
            "train",
            &path("dataset"),
            "--out",
            &path("model.safetensors"),
            "--resume",
            &path("model.safetensors"),
            "--epochs",
            epochs,
            "--lr",
            "1e-3",
        ])
    };
    resume_to("6");
    let csv = std::fs::read_to_string(dir.join("model.safetensors.loss.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6, "{csv}");
    // A curve written before the validation groups had columns gets them, empty, on resume.
    let old_columns: String = csv
        .lines()
        .map(|l| l.split(',').take(9).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    std::fs::write(dir.join("model.safetensors.loss.csv"), &old_columns).unwrap();
    resume_to("7");
    let csv = std::fs::read_to_string(dir.join("model.safetensors.loss.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 7, "{csv}");
    assert!(csv.starts_with(&csv_header()), "{csv}");
    for line in csv.lines() {
        assert_eq!(line.split(',').count(), 11, "{line}");
    }

    // Retarget a clip the network never saw: the target body's bones, the source's frames.
    let held_out = clip("OLD-1.bvh");
    // `retarget --model` of the held-out clip into `out`, with `extra` flags; its report.
    let retarget = |out: &str, extra: &[&str]| -> serde_json::Value {
        let common = [
            "retarget", &held_out, "--out", out, "--legs", "1.3", "--arms", "0.8",
        ];
        let model = [
            "--model",
            &path("model.safetensors"),
            "--iterations",
            "50",
            "--json",
        ];
        serde_json::from_slice(&cli_ok(&[&common[..], &model[..], extra].concat())).unwrap()
    };
    let report = retarget(&path("old.bvh"), &[]);
    assert!(
        report["method"].as_str().unwrap().starts_with("network"),
        "{report}"
    );
    let optimizer = &report["optimizer"];
    assert!(
        optimizer["objective_after"].as_f64() < optimizer["objective_before"].as_f64(),
        "{optimizer}"
    );
    check_output(
        &style.join("OLD-1.bvh"),
        &dir.join("old.bvh"),
        &symmetric_ratios(0.8, 1.3, 1.0),
    );

    // Planting the feet after the fit (the default): fewer slides than the fit alone, nothing
    // under the floor. (This toy network's feet are too far off for the holds to beat a plain
    // scaled copy, 339 slides against 52; the 3-epoch paper model on the README's CMU walk
    // does: 277 against 371.)
    let planted = report.clone();
    let unplanted_config = dir.join("unplanted.toml");
    std::fs::write(&unplanted_config, "[output]\nplant_feet = false\n").unwrap();
    let unplanted = retarget(
        &path("old-unplanted.bvh"),
        &["--config", unplanted_config.to_str().unwrap()],
    );
    let slides = |r: &serde_json::Value, key: &str| r[key].as_u64().unwrap();
    assert!(
        slides(&planted, "contact_steps_over_0.5_cm")
            < slides(&unplanted, "contact_steps_over_0.5_cm"),
        "{planted} {unplanted}"
    );
    assert!(
        planted["deepest_under_floor_cm"].as_f64().unwrap() < 0.1,
        "{planted}"
    );
    check_output(
        &style.join("OLD-1.bvh"),
        &dir.join("old-unplanted.bvh"),
        &symmetric_ratios(0.8, 1.3, 1.0),
    );

    // The optimizer's effect on the network's answer, measured by eval.
    let out = cli_ok(&[
        "eval",
        &held_out,
        "--legs",
        "1.3",
        "--arms",
        "0.8",
        "--model",
        &path("model.safetensors"),
        "--iterations",
        "50",
        "--json",
    ]);
    let eval: serde_json::Value = serde_json::from_slice(&out).unwrap();
    let overall = &eval["overall"];
    let measure = |method: &str, what: &str| overall[method][what].as_f64().unwrap();
    let (bones_before, bones_after) = (
        measure("network", "bone_error_mean_percent"),
        measure("network+opt", "bone_error_mean_percent"),
    );
    let (skate_before, skate_after) = (
        measure("network", "foot_skating_cm_per_s"),
        measure("network+opt", "foot_skating_cm_per_s"),
    );
    // Measured with this recipe (6 epochs, release build) for seeds 0 to 4: bone error
    // 35.6 -> 19.5, 25.8 -> 19.3, 26.6 -> 17.8, 34.8 -> 21.3, 29.9 -> 21.9%, always down by a
    // quarter or more. Skating is not held: the objective trades feet against bones, and it
    // fell on four seeds (64 -> 40 cm/s on seed 0) but rose on seed 4 (42 -> 58 cm/s).
    assert!(
        bones_after < bones_before,
        "bone error {bones_before:.2}% -> {bones_after:.2}%"
    );
    eprintln!("skating {skate_before:.1} -> {skate_after:.1} cm/s");
    assert!(
        measure("output", "bone_error_max_percent") < 0.01,
        "the output BVH keeps the target bones"
    );
    // eval's distance to the baseline is the mean joint distance between what retarget wrote
    // with the model and without it (OLD-1 is at 60 fps, eval's rate: frame for frame).
    cli_ok(&[
        "retarget",
        &held_out,
        "--out",
        &path("old-baseline.bvh"),
        "--legs",
        "1.3",
        "--arms",
        "0.8",
        "--method",
        "baseline",
    ]);
    let positions = |name: &str| {
        MappedClip::read(dir.join(name), None)
            .unwrap()
            .positions_60fps()
    };
    let (network, baseline) = (positions("old.bvh"), positions("old-baseline.bvh"));
    assert_eq!(network.len(), baseline.len());
    let distance: f64 = network
        .iter()
        .zip(&baseline)
        .flat_map(|(a, b)| (0..JOINT_COUNT).map(move |j| (a[j] - b[j]).norm()))
        .sum::<f64>()
        / (network.len() * JOINT_COUNT) as f64;
    let reported = measure("output", "position_error_cm");
    assert!(
        (reported - distance).abs() < 1e-6 * distance,
        "eval says {reported} cm from the baseline, the files are {distance} cm apart"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
