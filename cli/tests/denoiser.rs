//! The learned denoiser end to end on real clips: `prepare` CMU style walks, `train-denoiser`
//! (its bank of solved filters) on their normalized sources, then `eval --denoiser` and `retarget --denoiser` on a clip it
//! never saw. Its answer must keep the body's bones and stand nearer the clean motion than
//! the noisy baseline, and `retarget` must write what `eval` measured.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use common::cli_ok;
use mocap_skeleton::MappedClip;

#[test]
fn a_trained_denoiser_cleans_a_jittered_clip_it_never_saw() {
    let Some(data) =
        mocap_data::mocap_data("a_trained_denoiser_cleans_a_jittered_clip_it_never_saw")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-denoiser-{}", std::process::id()));
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let style = data.join("cmu21/style");
    let clips: Vec<String> = [
        "HAPPY",
        "SNEAKY",
        "DEPRESSED",
        "ZOMBIE",
        "STRUTTING-1",
        "STRUTTING-2",
        "OLD-2",
    ]
    .iter()
    .map(|c| style.join(format!("{c}.bvh")).to_str().unwrap().to_string())
    .collect();
    let mut prepare: Vec<&str> = vec!["prepare"];
    prepare.extend(clips.iter().map(String::as_str));
    let dataset = path("dataset");
    prepare.extend(["--out", &dataset, "--mirror", "--hold-out", "ZOMBIE"]);
    cli_ok(&prepare);
    let denoiser = path("denoiser.safetensors");
    let report: serde_json::Value = serde_json::from_slice(&cli_ok(&[
        "train-denoiser",
        &dataset,
        "--out",
        &denoiser,
        "--json",
    ]))
    .unwrap();
    // The validation clips (ZOMBIE's windows) at 1 cm of jitter: the solved bank cleans
    // them, and it is what was written (nothing else to train by default).
    let v = &report["last_epoch"]["validation_1cm"];
    assert_eq!(report["start"], report["last_epoch"], "{report}");
    assert!(
        v["denoised_cm"].as_f64().unwrap() < 0.8 * v["noisy_cm"].as_f64().unwrap(),
        "{report}"
    );

    // OLD-1, never trained on, at 60 fps: the files `retarget` writes are eval's frames.
    let clip = style.join("OLD-1.bvh");
    let clip = clip.to_str().unwrap();
    let eval = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["eval", clip, "--legs", "1.3", "--arms", "0.8", "--json"];
        args.extend_from_slice(extra);
        args.extend(["--denoiser", &denoiser]);
        serde_json::from_slice(&cli_ok(&args)).unwrap()
    };
    let get = |report: &serde_json::Value, method: &str, measure: &str| {
        report["overall"][method][measure]
            .as_f64()
            .unwrap_or_else(|| panic!("no {method} {measure} in {report}"))
    };
    let clean = eval(&[]);
    assert_eq!(clean["denoiser"], denoiser.as_str());
    assert!(
        get(&clean, "denoised", "bone_error_max_percent") < 1e-6,
        "{clean}"
    );
    let jittered = eval(&["--jitter", "1"]);
    let methods: Vec<&str> = jittered["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    assert_eq!(
        methods,
        ["copy", "baseline", "filtered", "denoised", "refined"]
    );
    let from_clean = |m: &str| get(&jittered, m, "clean_position_error_cm");
    assert!(
        from_clean("denoised") < 0.7 * from_clean("baseline"),
        "{jittered}"
    );
    assert!(
        get(&jittered, "denoised", "jerk_cm_per_s3")
            < 0.5 * get(&jittered, "baseline", "jerk_cm_per_s3"),
        "{jittered}"
    );

    // `retarget --denoiser` writes the denoised row's motion: the eval of the file it wrote
    // against the clean source's baseline file is that row's distance to the baseline.
    let retarget = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "retarget", clip, "--legs", "1.3", "--arms", "0.8", "--out", out,
        ];
        args.extend_from_slice(extra);
        cli_ok(&args)
    };
    let (out, baseline_out) = (path("denoised.bvh"), path("baseline.bvh"));
    retarget(&out, &["--denoiser", &denoiser]);
    retarget(&baseline_out, &["--method", "baseline"]);
    let positions = |file: &str| MappedClip::read(file, None).unwrap().positions_60fps();
    let (a, b) = (positions(&out), positions(&baseline_out));
    assert_eq!(a.len(), b.len());
    let distance = a
        .iter()
        .zip(&b)
        .flat_map(|(p, q)| p.iter().zip(q).map(|(p, q)| (p - q).norm()))
        .sum::<f64>()
        / (a.len() * a[0].len()) as f64;
    let measured = get(&clean, "denoised", "position_error_cm");
    assert!(
        (distance - measured).abs() < 1e-6 * measured,
        "the written file is {distance} cm from the baseline's; eval measured {measured}"
    );

    // The report says what the denoiser found and did: on the source jittered by 1 cm (0.58
    // per coordinate, a little less once the normalizing fit has taken its share) the noise
    // it estimated and stretches smoothed; on the clean source, little noise.
    let report = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["--denoiser", denoiser.as_str(), "--json", "--force"];
        args.extend_from_slice(extra);
        let text = retarget(&path("reported.bvh"), &args);
        serde_json::from_slice::<serde_json::Value>(&text).unwrap()["denoiser"].clone()
    };
    let noisy = report(&["--jitter", "1"]);
    let quiet = report(&[]);
    let noise = |r: &serde_json::Value| r["noise_cm_per_coordinate"].as_f64().unwrap();
    let white = |r: &serde_json::Value| r["white_noise_cm_per_coordinate"].as_f64().unwrap();
    assert!((0.35..0.7).contains(&noise(&noisy)), "{noisy}");
    assert!(
        (noise(&noisy) - white(&noisy)).abs() < 0.05,
        "white noise read as smoothed: {noisy}"
    );
    assert!(noise(&quiet) < 0.15, "{quiet}");
    // The same noise smoothed at 15 Hz on the way: its fourth differences see little of it,
    // the spectrum most.
    let smoothed = report(&["--jitter", "1", "--jitter-hz", "15"]);
    assert!((0.3..0.7).contains(&noise(&smoothed)), "{smoothed}");
    assert!(white(&smoothed) < 0.5 * noise(&smoothed), "{smoothed}");
    let levels: Vec<f64> = noisy["stretch_levels_cm"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let frames = a.len();
    assert_eq!(
        levels.len(),
        frames.div_ceil(60).saturating_sub(1).max(1),
        "{noisy}"
    );
    assert!(levels.iter().all(|l| (0.0..=1.2).contains(l)) && levels.iter().any(|&l| l > 0.0));
    std::fs::remove_dir_all(&dir).ok();
}
