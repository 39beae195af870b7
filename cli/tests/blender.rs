//! Blender's BVH importer, the reader animators use, on our output and on real clips: the world
//! positions it computes must be ours.
//!
//! `.ci/run` installs Debian's `blender`; elsewhere the test says it was skipped without it.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::Path;
use std::process::Command;

use mocap_io::Bvh;
use mocap_skeleton::Motion;

fn blender_available() -> bool {
    let found = Command::new("blender")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        assert!(
            !mocap_data::under_ci(),
            "CI must install Debian's blender (see .ci/run)"
        );
        eprintln!("skipped: needs Blender (apt-get install blender)");
    }
    found
}

/// `frame,joint,x,y,z` rows as Blender computes them, in the file's axes.
fn blender_positions(bvh: &Path) -> Vec<(usize, String, [f64; 3])> {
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
    csv.lines()
        .skip(1)
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[1].to_string(),
                [
                    f[2].parse().unwrap(),
                    f[3].parse().unwrap(),
                    f[4].parse().unwrap(),
                ],
            )
        })
        .collect()
}

/// The largest distance between Blender's positions and mocap-skeleton's for a file.
fn worst_difference(bvh: &Path) -> f64 {
    let motion = Motion::from_bvh(&Bvh::read_file(bvh).unwrap(), 1.0).unwrap();
    let ours = motion.world_positions();
    let names = motion.skeleton().names();
    let theirs = blender_positions(bvh);
    assert_eq!(theirs.len(), ours.len() * names.len(), "{}", bvh.display());
    theirs
        .iter()
        .map(|(frame, name, p)| {
            let j = names
                .iter()
                .position(|n| n == name)
                .unwrap_or_else(|| panic!("Blender bone {name}"));
            let q = ours[*frame][j];
            ((p[0] - q.x).powi(2) + (p[1] - q.y).powi(2) + (p[2] - q.z).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

#[test]
fn blender_reads_real_clips_and_our_output_as_we_do() {
    let Some(data) = mocap_data::mocap_data("blender_reads_real_clips_and_our_output_as_we_do")
    else {
        return;
    };
    if !blender_available() {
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
    let status = Command::new(env!("CARGO_BIN_EXE_cli"))
        .args([
            "retarget",
            data.join("fixtures/bandai22_walk_happy_002.bvh")
                .to_str()
                .unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--legs",
            "1.3",
            "--arms",
            "0.8",
        ])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let worst = worst_difference(&out);
    eprintln!("retargeted: Blender and mocap-skeleton agree to {worst:.2e} cm");
    assert!(worst < 1e-3, "Blender reads our output {worst} cm off");
    std::fs::remove_dir_all(&dir).unwrap();
}
