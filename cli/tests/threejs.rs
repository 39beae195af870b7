//! Our BVH output read by three.js's BVHLoader, an independent reader with its own reading of
//! OFFSET and position channels: the world positions it computes must be ours.
//!
//! `.ci/run` installs three.js with npm under `target/threejs`; elsewhere the test says it was
//! skipped when three.js or node is missing.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{PositionRow, parse_positions_csv, worst_difference};

fn three_dir(test: &str) -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/threejs/node_modules/three");
    let node = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if node && dir.join("build/three.module.js").exists() {
        return Some(dir);
    }
    mocap_data::skip(
        test,
        &format!(
            "needs node and three.js under {} (npm install --prefix target/threejs three@0.187.0; .ci/run installs it)",
            dir.display()
        ),
    );
    None
}

/// `frame,joint,x,y,z` rows as three.js computes them.
fn threejs_positions(three: &Path, bvh: &Path) -> Vec<PositionRow> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/threejs/bvh_positions.mjs");
    let out = Command::new("node")
        .arg(script)
        .arg(bvh)
        .env("THREE_DIR", three)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    parse_positions_csv(&String::from_utf8(out.stdout).unwrap())
}

#[test]
fn threejs_reads_our_retargeted_bvh_as_we_do() {
    let Some(data) = mocap_data::mocap_data("threejs_reads_our_retargeted_bvh_as_we_do") else {
        return;
    };
    let Some(three) = three_dir("threejs_reads_our_retargeted_bvh_as_we_do") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-threejs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for clip in [
        "fixtures/bandai22_walk_happy_002.bvh",
        "cmu21/content/walk.bvh",
    ] {
        let out = dir.join("out.bvh");
        let source = data.join(clip);
        common::cli_ok(&[
            "retarget",
            source.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--legs",
            "1.3",
            "--spine",
            "0.8",
            "--force",
        ]);
        // three.js keeps keyframes in f32: a few millionths of the 200 cm the clip travels.
        let worst = worst_difference(&out, &threejs_positions(&three, &out));
        eprintln!("{clip}: three.js and mocap-skeleton agree to {worst:.2e} cm");
        assert!(
            worst < 1e-3,
            "{clip}: three.js reads our output {worst} cm off"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
