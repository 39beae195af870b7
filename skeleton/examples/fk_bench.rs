//! Forward kinematics time per frame on a real clip (31-joint CMU by default).
//!
//! ```text
//! cargo run --release -p mocap-skeleton --example fk_bench -- [clip.bvh]
//! ```
//! Default clip: `$MOCAP_DATA/cmu31/pfnn_holden/LocomotionFlat04_000.bvh`. Prints the best of
//! five passes over every frame, and the same for canonical positions through the joint map
//! and for the 69 features.

use std::time::Instant;

use mocap_io::Bvh;
use mocap_skeleton::nalgebra::{UnitQuaternion, Vector3};
use mocap_skeleton::{MappedClip, Motion, features};

fn best_of_five(mut pass: impl FnMut()) -> f64 {
    (0..5)
        .map(|_| {
            let start = Instant::now();
            pass();
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        let data = std::env::var("MOCAP_DATA").unwrap_or_else(|_| "../shared/data".to_string());
        format!("{data}/cmu31/pfnn_holden/LocomotionFlat04_000.bvh")
    });
    let bvh = Bvh::read_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let clip = MappedClip::new(&bvh, None).expect("a map fits");
    let (unit, motion) = (clip.unit, &clip.motion);
    let skeleton = motion.skeleton();
    let frames = motion.frame_count();
    let n = skeleton.len();
    println!("{path}: {n} joints, {frames} frames");

    let mut positions = vec![Vector3::zeros(); n];
    let mut world = vec![UnitQuaternion::identity(); n];
    let seconds = best_of_five(|| {
        for f in 0..frames {
            skeleton.forward_kinematics_into(
                motion.translations(f),
                motion.rotations(f),
                &mut positions,
                &mut world,
            );
            std::hint::black_box(&positions);
        }
    });
    println!(
        "forward kinematics      {:>8.3} us per frame ({:.2} ns per joint)",
        seconds / frames as f64 * 1e6,
        seconds / (frames * n) as f64 * 1e9
    );

    let resolved = &clip.resolved;
    let mut canonical = Vec::new();
    let seconds =
        best_of_five(|| canonical = std::hint::black_box(resolved.motion_positions(motion)));
    println!(
        "canonical positions     {:>8.3} us per frame",
        seconds / frames as f64 * 1e6
    );

    let seconds = best_of_five(|| {
        std::hint::black_box(features(&canonical));
    });
    println!(
        "69 features             {:>8.3} us per frame",
        seconds / frames as f64 * 1e6
    );

    let seconds = best_of_five(|| {
        std::hint::black_box(Motion::from_bvh(&bvh, unit).expect("valid"));
    });
    println!(
        "BVH channels to motion  {:>8.3} us per frame",
        seconds / frames as f64 * 1e6
    );
}
