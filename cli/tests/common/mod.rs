//! What the tests that hold other readers (Blender, three.js) to ours share.

#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

use mocap_io::Bvh;
use mocap_skeleton::{Body, JOINT_COUNT, MappedClip, Motion, PARENTS, Ratios};

/// One row of a `frame,joint,x,y,z` CSV.
pub(crate) type PositionRow = (usize, String, [f64; 3]);

/// The rows of a `frame,joint,x,y,z` CSV (header first).
pub(crate) fn parse_positions_csv(csv: &str) -> Vec<PositionRow> {
    csv.lines()
        .skip(1)
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let number =
                |i: usize| -> f64 { f[i].parse().unwrap_or_else(|_| panic!("bad row {line}")) };
            (
                f[0].parse().unwrap(),
                f[1].to_string(),
                [number(2), number(3), number(4)],
            )
        })
        .collect()
}

/// The largest distance between another reader's joint positions and mocap-skeleton's for the
/// same file (read in file units); every joint of every frame must be there.
pub(crate) fn worst_difference(bvh: &Path, theirs: &[PositionRow]) -> f64 {
    let motion = Motion::from_bvh(&Bvh::read_file(bvh).unwrap(), 1.0).unwrap();
    let ours = motion.world_positions();
    let names = motion.skeleton().names();
    assert_eq!(theirs.len(), ours.len() * names.len(), "{}", bvh.display());
    theirs
        .iter()
        .map(|(frame, name, p)| {
            let j = names
                .iter()
                .position(|n| n == name)
                .unwrap_or_else(|| panic!("joint {name}"));
            let q = ours[*frame][j];
            ((p[0] - q.x).powi(2) + (p[1] - q.y).powi(2) + (p[2] - q.z).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Runs `cli` with these arguments and returns its stdout; fails the test if it fails.
pub(crate) fn cli_ok(args: &[&str]) -> Vec<u8> {
    let out = Command::new(env!("CARGO_BIN_EXE_cli"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cli {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// Reads the output back and checks its frames, rate and every bone against `ratios`.
pub(crate) fn check_output(source: &Path, out: &Path, ratios: &Ratios) {
    let source = MappedClip::read(source, None).unwrap();
    let result = MappedClip::read(out, None).unwrap();
    assert_eq!(
        result.map.name, "canonical",
        "our output maps as our own body"
    );
    assert_eq!(result.motion.frame_count(), source.motion.frame_count());
    assert!((result.motion.fps() - source.motion.fps()).abs() < 1e-9);
    let body = Body::reference().scaled(ratios);
    for (f, p) in result
        .resolved
        .motion_positions(&result.motion)
        .iter()
        .enumerate()
    {
        for child in 1..JOINT_COUNT {
            let length = (p[child] - p[PARENTS[child].unwrap()]).norm();
            let want = body.length(child);
            assert!(
                (length - want).abs() <= 1e-4 * want,
                "frame {f} bone {child}: {length} vs {want}"
            );
        }
    }
}
