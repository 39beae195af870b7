//! The baseline retargeter on real clips, with the figures that say how well it did.
//!
//! ```text
//! cargo run --release -p mocap-dataset --example baseline_report -- <clip.bvh>...
//! ```
//! Per clip: the Procrustes scale, how far normalization lands from the alpha-scaled source
//! (mean and max over all joints and frames), and for a few bodies how far contact feet
//! slide, how deep any foot goes under the floor, and leg IK convergence.

use std::time::Instant;

use mocap_dataset::{NORMALIZE_WEIGHTS, augment, leg_ik, normalize};
use mocap_ik::fitting_ik;
use mocap_skeleton::{Body, CONTACT_JOINTS, MappedClip, foot_contacts, symmetric_ratios};

fn main() {
    let mut clips: Vec<String> = std::env::args().skip(1).collect();
    if clips.is_empty() {
        let data = std::env::var("MOCAP_DATA").unwrap_or_else(|_| "../shared/data".to_string());
        clips = vec![
            format!("{data}/cmu21/content/walk.bvh"),
            format!("{data}/fixtures/bandai22_walk_happy_002.bvh"),
            format!("{data}/cmu31/pfnn_holden/LocomotionFlat04_000.bvh"),
        ];
    }
    let reference = Body::reference();
    for clip in &clips {
        let mapped = MappedClip::read(clip, None).unwrap_or_else(|e| panic!("{clip}: {e}"));
        let positions = mapped.positions_60fps();
        let start = Instant::now();
        let normalized = normalize(&positions, &reference, &NORMALIZE_WEIGHTS, fitting_ik())
            .expect("normalizes");
        let normalize_time = start.elapsed().as_secs_f64();
        let (mean, max) = normalized.target_errors();
        println!(
            "{clip}\n  {} frames at 60 fps, map {}, alpha {:.4}; normalized vs alpha-scaled source: mean {mean:.3} cm, max {max:.3} cm ({:.1} us a frame)",
            positions.len(),
            mapped.map.name,
            normalized.alpha,
            normalize_time / positions.len() as f64 * 1e6
        );
        let contacts = foot_contacts(&normalized.positions);
        for ratios in [
            symmetric_ratios(1.0, 1.0, 1.0),
            symmetric_ratios(0.8, 1.8, 0.8),
            symmetric_ratios(1.8, 0.8, 1.3),
        ] {
            let start = Instant::now();
            let result = augment(&normalized.motion, &contacts, &reference, &ratios, leg_ik());
            let seconds = start.elapsed().as_secs_f64();
            let mut slide: f64 = 0.0;
            let mut horizontal: f64 = 0.0;
            let (mut steps, mut over) = (0usize, 0usize);
            let mut depth: f64 = 0.0;
            for t in 0..result.positions.len() {
                for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
                    depth = depth.max(-result.positions[t][j].y);
                    if t + 1 < result.positions.len() && contacts[t][k] && contacts[t + 1][k] {
                        let step = result.positions[t + 1][j] - result.positions[t][j];
                        slide = slide.max(step.norm());
                        horizontal = horizontal.max(step.x.hypot(step.z));
                        steps += 1;
                        over += usize::from(step.x.hypot(step.z) > 0.5);
                    }
                }
            }
            let converged = result
                .leg_reports
                .iter()
                .filter(|(_, r)| r.converged)
                .count();
            let upper: f64 = result
                .positions
                .iter()
                .zip(&normalized.positions)
                .map(|(a, b)| (a[12] - b[12]).norm())
                .fold(0.0, f64::max);
            println!(
                "  ratios {:?}: contact feet move up to {horizontal:.3} cm/frame horizontally ({slide:.3} in 3D; {over} of {steps} contact steps over 0.5 cm), deepest foot {depth:.4} cm under the floor, leg IK on {} frames ({} converged), head moved up to {upper:.2} cm from the normalized; {:.1} us a frame",
                [ratios[0], ratios[2], ratios[4]],
                result.leg_reports.len(),
                converged,
                seconds / result.positions.len() as f64 * 1e6
            );
        }
    }
}
