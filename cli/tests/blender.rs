//! Blender's BVH importer, the reader animators use, on our output (the canonical body, and
//! the user's rig with `--onto`) and on real clips: the world positions it computes must be
//! ours.
//!
//! `.ci/run` installs Debian's `blender`; elsewhere the test says it was skipped without it.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::Path;
use std::process::Command;

use common::{PositionRow, parse_positions_csv};

fn blender_available(test: &str) -> bool {
    mocap_data::tool_runs(
        test,
        "blender",
        &["--version"],
        "needs Blender (apt-get install blender; .ci/run installs it)",
    )
}

/// `frame,joint,x,y,z` rows as Blender computes them, in the file's axes.
fn blender_positions(bvh: &Path) -> Vec<PositionRow> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/blender/bvh_positions.py");
    let out = Command::new("blender")
        .args(["-b", "--factory-startup", "--python"])
        .arg(script)
        .arg("--")
        .arg(bvh)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let csv = text
        .split("BEGIN-CSV\n")
        .nth(1)
        .and_then(|rest| rest.split("END-CSV").next())
        .unwrap_or_else(|| {
            panic!(
                "no CSV from Blender: {text}{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    parse_positions_csv(csv)
}

/// The largest distance between Blender's positions and mocap-skeleton's for a file.
fn worst_difference(bvh: &Path) -> f64 {
    common::worst_difference(bvh, &blender_positions(bvh))
}

#[test]
fn blender_reads_real_clips_and_our_output_as_we_do() {
    let Some(data) = mocap_data::mocap_data("blender_reads_real_clips_and_our_output_as_we_do")
    else {
        return;
    };
    if !blender_available("blender_reads_real_clips_and_our_output_as_we_do") {
        return;
    }
    // Bandai's joints all carry 6 channels: Blender, like us, lets them replace the OFFSET.
    for clip in [
        "fixtures/bandai22_walk_happy_002.bvh",
        "fixtures/cmu21_walk.bvh",
    ] {
        let worst = worst_difference(&data.join(clip));
        eprintln!("{clip}: Blender and mocap-skeleton agree to {worst:.2e}");
        // Blender computes in f32: a few millionths of the distances the clip covers.
        assert!(worst < 1e-3, "{clip}: Blender reads it {worst} units off");
    }
    let dir = std::env::temp_dir().join(format!("mocap-cli-blender-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out.bvh");
    let source = data.join("fixtures/bandai22_walk_happy_002.bvh");
    common::cli_ok(&[
        "retarget",
        source.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--legs",
        "1.3",
        "--arms",
        "0.8",
    ]);
    let worst = worst_difference(&out);
    eprintln!("retargeted: Blender and mocap-skeleton agree to {worst:.2e} cm");
    assert!(worst < 1e-3, "Blender reads our output {worst} cm off");
    // On the user's own rig (`--onto`): the Bandai rig (6 channels on every joint) and the CMU
    // rest pose (31 joints, CMU units), each taking the other's motion.
    for (source, rig, name) in [
        (
            "fixtures/cmu21_walk.bvh",
            "fixtures/bandai22_walk_happy_002.bvh",
            "onto-bandai",
        ),
        (
            "fixtures/bandai22_walk_happy_002.bvh",
            "fixtures/cmu31_pfnn_rest_pose.bvh",
            "onto-cmu",
        ),
    ] {
        let out = dir.join(format!("{name}.bvh"));
        common::cli_ok(&[
            "retarget",
            data.join(source).to_str().unwrap(),
            "--onto",
            data.join(rig).to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let worst = worst_difference(&out);
        eprintln!("{name}: Blender and mocap-skeleton agree to {worst:.2e} file units");
        assert!(
            worst < 1e-3,
            "Blender reads the {name} output {worst} units off"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
