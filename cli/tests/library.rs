//! The library does what the command does: `mocap-pipeline`'s `retarget_with_model` example
//! writes the same bytes as `mocap retarget --model` on the same input.

use std::path::{Path, PathBuf};
use std::process::Command;

use mocap_ik::{fit_body, fitting_ik};
use mocap_nn::{Checkpoint, FeatureStats, Model, ModelConfig};
use mocap_skeleton::{Body, JOINT_COUNT, synthetic_walk};

/// A small network with its statistics, written as `train` writes a checkpoint. Untrained:
/// what it answers does not matter here, only that both paths answer alike.
fn write_model(path: &Path) {
    let config = ModelConfig {
        frames: 64,
        channels: 69,
        ratios: 5,
        widths: [8, 8, 8],
        kernel: 3,
    };
    let stats = FeatureStats {
        x_mean: vec![0.0; 69],
        x_std: vec![10.0; 69],
        y_mean: vec![0.0; 69],
        y_std: vec![10.0; 69],
    };
    let checkpoint = Checkpoint {
        model: Model::new(config, 7),
        stats: Some(stats),
        training: None,
    };
    checkpoint.save(path).unwrap();
}

/// The example's binary, built as `cargo test` builds the workspace's examples (built here
/// when only this package's tests run).
fn example() -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let built = Command::new(cargo)
        .args([
            "build",
            "-q",
            "-p",
            "mocap-pipeline",
            "--example",
            "retarget_with_model",
        ])
        .status()
        .unwrap();
    assert!(built.success());
    let profile = std::env::current_exe().unwrap();
    // target/<profile>/deps/<this test> -> target/<profile>/examples/
    let examples = profile.parent().unwrap().parent().unwrap().join("examples");
    examples.join(format!(
        "retarget_with_model{}",
        std::env::consts::EXE_SUFFIX
    ))
}

#[test]
fn the_library_example_writes_what_retarget_writes() {
    let dir = std::env::temp_dir().join(format!("mocap-cli-library-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (clip, model) = (dir.join("walk.bvh"), dir.join("model.safetensors"));
    let (motion, _) = fit_body(
        &Body::reference(),
        &synthetic_walk(5.0),
        &[1.0; JOINT_COUNT],
        fitting_ik(),
    );
    std::fs::write(&clip, motion.to_bvh(1.0).to_text()).unwrap();
    write_model(&model);
    let (by_command, by_library) = (dir.join("command.bvh"), dir.join("library.bvh"));
    let path = |p: &Path| p.to_str().unwrap().to_string();
    let command = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(["retarget", &path(&clip), "--out", &path(&by_command)])
        .args(["--model", &path(&model), "--arms", "0.8", "--legs", "1.3"])
        .output()
        .unwrap();
    assert!(
        command.status.success(),
        "{}",
        String::from_utf8_lossy(&command.stderr)
    );
    let library = Command::new(example())
        .args([path(&clip), path(&model), path(&by_library)])
        .output()
        .unwrap();
    assert!(
        library.status.success(),
        "{}",
        String::from_utf8_lossy(&library.stderr)
    );
    let (a, b) = (
        std::fs::read(&by_command).unwrap(),
        std::fs::read(&by_library).unwrap(),
    );
    assert!(a.len() > 10_000, "{} bytes", a.len());
    assert!(
        a == b,
        "the two files differ ({} and {} bytes)",
        a.len(),
        b.len()
    );
    // Another body gives another file: the comparison can tell them apart.
    let other = dir.join("other.bvh");
    let library = Command::new(example())
        .args([
            path(&clip),
            path(&model),
            path(&other),
            "1.2".into(),
            "0.9".into(),
            "1.0".into(),
        ])
        .output()
        .unwrap();
    assert!(library.status.success());
    assert!(std::fs::read(&other).unwrap() != a);
    std::fs::remove_dir_all(&dir).unwrap();
}
