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
    let out = Command::new(env!("CARGO_BIN_EXE_mocap"))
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
    check_output_on(source, out, &Body::reference().scaled(ratios));
}

/// [`check_output`] for any body: every bone of the output has that body's length.
pub(crate) fn check_output_on(source: &Path, out: &Path, body: &Body) {
    let source = MappedClip::read(source, None).unwrap();
    let result = MappedClip::read(out, None).unwrap();
    assert_eq!(
        result.map.name, "canonical",
        "our output maps as our own body"
    );
    assert_eq!(result.motion.frame_count(), source.motion.frame_count());
    assert!((result.motion.fps() - source.motion.fps()).abs() < 1e-9);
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

/// How contact feet move in a written BVH, measured from the file at its own frame rate: read
/// back through its map and forward kinematics; a step of a heel or toe between two frames
/// counts as a contact step when the given contacts (60 fps) hold it over the whole interval.
/// Lengths are per 1/60 s (a step at 30 fps counts half), so that 0.5 cm means the same speed,
/// 30 cm/s, whatever the file's rate.
#[derive(Debug)]
pub(crate) struct FeetInFile {
    /// Contact steps measured.
    pub steps: usize,
    /// Of those, steps over 0.5 cm a 1/60 s horizontally.
    pub over_half_cm: usize,
    /// The largest horizontal contact step, cm a 1/60 s.
    pub worst_step: f64,
    /// The deepest any heel or toe goes under the floor (y = 0), cm.
    pub deepest: f64,
}

impl FeetInFile {
    pub(crate) fn measure_file(bvh: &Path, contacts: &[[bool; 4]]) -> FeetInFile {
        let clip = MappedClip::read(bvh, None).unwrap();
        let positions = clip.resolved.motion_positions(&clip.motion);
        FeetInFile::measure(&positions, clip.motion.fps(), contacts)
    }

    /// `positions` at `fps`, `contacts` at 60 fps over the same time.
    pub(crate) fn measure(
        positions: &[mocap_skeleton::Positions],
        fps: f64,
        contacts: &[[bool; 4]],
    ) -> Self {
        let per_60th = fps / 60.0;
        let duration = |frames: usize| (frames.max(1) - 1) as f64;
        assert!(
            (duration(positions.len()) / fps - duration(contacts.len()) / 60.0).abs() < 1.0 / 30.0,
            "{} frames at {fps} fps, {} contact rows at 60 fps",
            positions.len(),
            contacts.len()
        );
        let last = contacts.len() - 1;
        let held = |k: usize, t: usize| {
            let from = ((t as f64 / per_60th).floor() as usize).min(last);
            let to = (((t + 1) as f64 / per_60th).ceil() as usize).min(last);
            (from..=to).all(|c| contacts[c][k])
        };
        let mut feet = FeetInFile {
            steps: 0,
            over_half_cm: 0,
            worst_step: 0.0,
            deepest: 0.0,
        };
        for t in 0..positions.len() {
            for (k, &j) in mocap_skeleton::CONTACT_JOINTS.iter().enumerate() {
                feet.deepest = feet.deepest.max(-positions[t][j].y);
                if t + 1 < positions.len() && held(k, t) {
                    let step = positions[t + 1][j] - positions[t][j];
                    let slide = step.x.hypot(step.z) * per_60th;
                    feet.steps += 1;
                    feet.over_half_cm += usize::from(slide > 0.5);
                    feet.worst_step = feet.worst_step.max(slide);
                }
            }
        }
        feet
    }
}
