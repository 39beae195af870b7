//! `mocap prepare` as a user runs it: a dataset from real clips, a bad clip skipped and
//! reported, outputs never replaced unasked.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use common::cli_ok;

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
            data.join("fixtures/cmu31_xia_depressed_18_000.bvh")
                .display()
                .to_string(),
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
    // kick: 296 frames at 60 fps, one window; swim: 419, two; walk: 162, one window padded;
    // the Xia clip: 53, under the second a clip needs; one is broken.
    assert_eq!(report["clips_read"], 5);
    assert_eq!(report["clips_written"], 3);
    assert_eq!(report["clips_padded"], 1);
    assert_eq!(report["rows"], 4 * 27);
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
    // The padded window says how much of it is motion, in the manifest and real_frames.npy.
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let real: Vec<u64> = manifest["windows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["frames"].as_u64().unwrap())
        .collect();
    assert_eq!(real.iter().filter(|&&f| f == 162).count(), 27, "{real:?}");
    assert_eq!(real.iter().filter(|&&f| f == 240).count(), 3 * 27);
    let reasons: Vec<&str> = skipped.iter().map(|s| s["why"].as_str().unwrap()).collect();
    assert!(
        reasons.iter().any(|r| r.contains("too short")),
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
        "real_frames.npy",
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

/// `prepare --shard I/N` splits the clips into disjoint parts by a stable hash of their path
/// below the input folder; the parts read together (`Dataset::open` each, statistics pooled)
/// hold the unsharded dataset's rows byte for byte and its statistics to the bit, and `train`
/// takes them all at once.
#[test]
fn shards_together_are_the_unsharded_dataset() {
    let Some(data) = mocap_data::mocap_data("shards_together_are_the_unsharded_dataset") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-shards-{}", std::process::id()));
    let inputs = dir.join("clips");
    // Clips in two folders, as a corpus is laid out; the shard hash sees `a/kick.bvh`.
    for (folder, clip) in [
        ("a", "kick"),
        ("a", "swim"),
        ("b", "dance"),
        ("b", "kick"),
        ("b", "swim"),
    ] {
        std::fs::create_dir_all(inputs.join(folder)).unwrap();
        std::fs::copy(
            data.join(format!("cmu21/content/{clip}.bvh")),
            inputs.join(format!("{folder}/{clip}.bvh")),
        )
        .unwrap();
    }
    let mocap = |args: &[&str]| serde_json::from_slice::<serde_json::Value>(&cli_ok(args)).unwrap();
    let prepare = |out: &std::path::Path| {
        let args = [
            "prepare",
            inputs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--validation",
            "0.4",
            "--json",
        ];
        mocap(&args)
    };
    let whole = dir.join("whole");
    let report = prepare(&whole);
    let parts: Vec<_> = (0..3).map(|i| dir.join(format!("shard-{i}"))).collect();
    let mut clips_in_parts = 0;
    for (i, part) in parts.iter().enumerate() {
        let shard = format!("{i}/3");
        // A shard may hold no clip of so few: then it says so and writes nothing.
        let out = Command::new(env!("CARGO_BIN_EXE_mocap"))
            .args([
                "prepare",
                inputs.to_str().unwrap(),
                "--out",
                part.to_str().unwrap(),
            ])
            .args(["--validation", "0.4", "--json", "--shard", &shard])
            .output()
            .unwrap();
        if out.status.success() {
            let part_report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            clips_in_parts += part_report["clips_read"].as_u64().unwrap();
        } else {
            let message = String::from_utf8_lossy(&out.stderr);
            assert!(message.contains("holds none of the clips"), "{message}");
        }
    }
    assert_eq!(
        clips_in_parts,
        report["clips_read"].as_u64().unwrap(),
        "every clip in exactly one shard"
    );
    let written: Vec<_> = parts.iter().filter(|p| p.exists()).cloned().collect();
    assert!(written.len() >= 2, "the five clips fall into one shard");

    // Every row of the whole dataset is in one shard, with the same bytes.
    let open = |folder: &std::path::Path| mocap_dataset::Dataset::open(folder).unwrap();
    let key = |folder: &std::path::Path| -> Vec<(String, u64, String)> {
        let manifest: serde_json::Value =
            serde_json::from_slice(&std::fs::read(folder.join("manifest.json")).unwrap()).unwrap();
        manifest["windows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| {
                (
                    w["clip"].as_str().unwrap().to_string(),
                    w["start"].as_u64().unwrap(),
                    w["ratios"].to_string(),
                )
            })
            .collect()
    };
    let whole_data = open(&whole);
    let shards: Vec<_> = written.iter().map(|p| (open(p), key(p))).collect();
    let n = whole_data.window_len();
    let (mut a, mut b) = (vec![0f32; n], vec![0f32; n]);
    let (mut fa, mut fb) = (
        vec![0u8; whole_data.window * 4],
        vec![0u8; whole_data.window * 4],
    );
    let mut found = 0;
    for (row, k) in key(&whole).iter().enumerate() {
        let (shard, shard_row) = shards
            .iter()
            .find_map(|(d, keys)| keys.iter().position(|x| x == k).map(|r| (d, r)))
            .unwrap_or_else(|| panic!("row {row} {k:?} is in no shard"));
        whole_data.read_x(row, &mut a).unwrap();
        shard.read_x(shard_row, &mut b).unwrap();
        assert!(
            a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()),
            "X of {k:?}"
        );
        whole_data.read_y(row, &mut a).unwrap();
        shard.read_y(shard_row, &mut b).unwrap();
        assert!(
            a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()),
            "Y of {k:?}"
        );
        whole_data.read_f(row, &mut fa).unwrap();
        shard.read_f(shard_row, &mut fb).unwrap();
        assert_eq!(fa, fb, "F of {k:?}");
        assert_eq!(whole_data.ratios(row), shard.ratios(shard_row));
        assert_eq!(whole_data.validation[row], shard.validation[shard_row]);
        found += 1;
    }
    let shard_rows: usize = shards.iter().map(|(d, _)| d.rows).sum();
    assert_eq!(found, shard_rows, "no row in a shard that the whole lacks");
    let datasets: Vec<_> = shards.into_iter().map(|(d, _)| d).collect();
    let pooled = mocap_dataset::pooled_statistics(&datasets).unwrap();
    for (name, pooled, whole) in [
        ("X mean", &pooled.x_mean, &whole_data.x_mean),
        ("X std", &pooled.x_std, &whole_data.x_std),
        ("Y mean", &pooled.y_mean, &whole_data.y_mean),
        ("Y std", &pooled.y_std, &whole_data.y_std),
    ] {
        let same = pooled
            .iter()
            .zip(whole)
            .all(|(p, w)| p.to_bits() == w.to_bits());
        assert!(same, "{name}: pooled {pooled:?}, whole {whole:?}");
    }

    numpy_reads(&whole, &whole_data);

    // `train` reads the shards together.
    let model = dir.join("model.safetensors");
    let mut args = vec!["train".to_string()];
    args.extend(written.iter().map(|p| p.display().to_string()));
    args.extend(
        [
            "--out",
            model.to_str().unwrap(),
            "--widths",
            "4,4,4",
            "--epochs",
            "1",
            "--batch",
            "4",
            "--json",
        ]
        .map(String::from),
    );
    let trained = mocap(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let training_rows = datasets
        .iter()
        .map(|d| d.validation.iter().filter(|v| !**v).count())
        .sum::<usize>();
    assert_eq!(
        trained["training_windows"].as_u64().unwrap() as usize,
        training_rows
    );
    let checkpoint = mocap_nn::Checkpoint::load(&model).unwrap();
    assert_eq!(checkpoint.stats.unwrap().x_mean, whole_data.x_mean);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// NumPy opens the dataset (`tools/python/dataset_numpy.py`: `numpy.load` of every array, X
/// through its index) and finds in its first and last rows what we read.
fn numpy_reads(folder: &std::path::Path, data: &mocap_dataset::Dataset) {
    if !mocap_data::tool_runs(
        "shards_together_are_the_unsharded_dataset (NumPy's reading)",
        "python3",
        &["-c", "import numpy"],
        "needs python3 with numpy (python3 -m pip install numpy; .ci/run installs it)",
    ) {
        return;
    }
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/python/dataset_numpy.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(folder)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["y_shape"][0].as_u64().unwrap() as usize, data.rows);
    assert_eq!(
        report["standardized_shape"],
        serde_json::json!([8, data.window, data.channels])
    );
    let n = data.window_len();
    let (mut values, mut flags) = (vec![0f32; n], vec![0u8; data.window * 4]);
    for row in [0, data.rows - 1] {
        let numpy = &report["rows"][row.to_string()];
        data.read_x(row, &mut values).unwrap();
        let x: f64 = values.iter().map(|&v| f64::from(v)).sum();
        data.read_y(row, &mut values).unwrap();
        let y: f64 = values.iter().map(|&v| f64::from(v)).sum();
        data.read_f(row, &mut flags).unwrap();
        let f: u64 = flags.iter().map(|&v| u64::from(v)).sum();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
        assert!(
            close(numpy["x_sum"].as_f64().unwrap(), x),
            "row {row}: X {numpy} vs {x}"
        );
        assert!(
            close(numpy["y_sum"].as_f64().unwrap(), y),
            "row {row}: Y {numpy} vs {y}"
        );
        assert_eq!(numpy["f_sum"].as_u64().unwrap(), f, "row {row}: F");
        let z: Vec<f32> = numpy["z"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        assert_eq!(z, data.ratios(row), "row {row}: Z");
        assert_eq!(
            numpy["real_frames"].as_u64().unwrap(),
            u64::from(data.real_frames[row]),
            "row {row}: real frames"
        );
    }
}

/// `prepare --mirror` adds each clip's mirror image beside it, named `#mirror` and on its
/// clip's side of the split, every body's bones kept.
#[test]
fn mirror_doubles_the_motion_on_the_clips_side_of_the_split() {
    let Some(data) =
        mocap_data::mocap_data("mirror_doubles_the_motion_on_the_clips_side_of_the_split")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-mirror-{}", std::process::id()));
    let out = dir.join("dataset");
    let (kick, swim) = (
        data.join("cmu21/content/kick.bvh"),
        data.join("cmu21/content/swim.bvh"),
    );
    let report: serde_json::Value = serde_json::from_slice(&cli_ok(&[
        "prepare",
        kick.to_str().unwrap(),
        swim.to_str().unwrap(),
        "--mirror",
        "--json",
        "--validation",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]))
    .unwrap();
    // kick has one window and swim two, on 27 bodies, each twice.
    assert_eq!(report["rows"], 2 * 3 * 27);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let windows = manifest["windows"].as_array().unwrap();
    let split_of = |clip: &str| -> Vec<String> {
        windows
            .iter()
            .filter(|w| w["clip"] == clip)
            .map(|w| w["split"].as_str().unwrap().to_string())
            .collect()
    };
    for clip in ["kick", "swim"] {
        let name = data
            .join(format!("cmu21/content/{clip}.bvh"))
            .display()
            .to_string();
        let (original, mirrored) = (split_of(&name), split_of(&format!("{name}#mirror")));
        assert_eq!(original.len(), mirrored.len(), "{clip}");
        assert!(!original.is_empty());
        assert!(
            original.iter().chain(&mirrored).all(|s| *s == original[0]),
            "{clip}: {original:?} / {mirrored:?}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The split hashes each clip's path below its input folder: the same clips reached by two
/// paths (a symbolic link, as another mount point would give) split the same.
#[cfg(unix)]
#[test]
fn the_split_does_not_depend_on_where_the_clips_are_mounted() {
    let Some(data) =
        mocap_data::mocap_data("the_split_does_not_depend_on_where_the_clips_are_mounted")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-mounts-{}", std::process::id()));
    let clips = dir.join("here/clips");
    std::fs::create_dir_all(&clips).unwrap();
    for clip in ["kick", "swim", "dance"] {
        std::fs::copy(
            data.join(format!("cmu21/content/{clip}.bvh")),
            clips.join(format!("{clip}.bvh")),
        )
        .unwrap();
    }
    std::os::unix::fs::symlink(&clips, dir.join("elsewhere")).unwrap();
    let split = |input: &std::path::Path, out: &str| {
        let out = dir.join(out);
        cli_ok(&[
            "prepare",
            input.to_str().unwrap(),
            "--validation",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ]);
        std::fs::read(out.join("split.npy")).unwrap()
    };
    let (a, b) = (split(&clips, "a"), split(&dir.join("elsewhere"), "b"));
    assert_eq!(a, b);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A `prepare` stopped by SIGTERM or SIGINT leaves no partial dataset behind, and says it was
/// stopped (exit code 130); a later run removes what a killed one (SIGKILL, no clean-up) left.
#[test]
fn a_stopped_prepare_leaves_no_partial_dataset() {
    let Some(data) = mocap_data::mocap_data("a_stopped_prepare_leaves_no_partial_dataset") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-stopped-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("data");
    let partials = || -> Vec<String> {
        std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".partial-"))
            .collect()
    };
    for signal in ["TERM", "INT", "KILL"] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mocap"))
            .args([
                "prepare",
                data.join("cmu31").to_str().unwrap(),
                "--map",
                "cmu",
            ])
            .args(["--out", out.to_str().unwrap(), "--force"])
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Stop it once it is writing.
        let started = std::time::Instant::now();
        while partials().is_empty() && started.elapsed().as_secs() < 60 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert!(!partials().is_empty(), "prepare never started writing");
        let killed = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let status = child.wait().unwrap();
        if signal == "KILL" {
            assert_eq!(
                partials().len(),
                1,
                "SIGKILL leaves the folder: {:?}",
                partials()
            );
        } else {
            assert_eq!(status.code(), Some(130), "SIG{signal}: {status:?}");
            assert!(partials().is_empty(), "SIG{signal} left {:?}", partials());
        }
        assert!(!out.exists(), "SIG{signal}: a dataset was written");
    }
    // The next run removes the killed one's folder (another process's, that no longer runs)
    // and writes the dataset.
    cli_ok(&[
        "prepare",
        data.join("cmu21/content").to_str().unwrap(),
        "--out",
        dir.join("other").to_str().unwrap(),
    ]);
    assert!(partials().is_empty(), "left: {:?}", partials());
    assert!(dir.join("other/manifest.json").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
