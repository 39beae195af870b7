//! Full-body IK on real motion: the canonical body (21 joints and 4 helpers) solved to all 21
//! canonical joint targets,
//! every frame warm-started from the previous one.
//!
//! ```text
//! cargo run --release -p mocap-ik --example ik_bench -- <clip.bvh>...
//! ```
//! Default clips: a CMU 31-joint walk and a Bandai walk under `$MOCAP_DATA`. The body is the
//! clip's own (median bone lengths), so targets are reachable up to the rig's helper joints;
//! the root moves. Reports time per frame (one core), iterations and residuals.

use std::time::Instant;

use mocap_ik::{fit_body, fitting_ik};
use mocap_skeleton::{Body, JOINT_COUNT, MappedClip};

fn main() {
    let mut clips: Vec<String> = std::env::args().skip(1).collect();
    if clips.is_empty() {
        let data = std::env::var("MOCAP_DATA").unwrap_or_else(|_| "../shared/data".to_string());
        clips = vec![
            format!("{data}/cmu31/pfnn_holden/LocomotionFlat04_000.bvh"),
            format!("{data}/fixtures/bandai22_walk_happy_002.bvh"),
            format!("{data}/cmu21/content/dance.bvh"),
        ];
    }
    let config = fitting_ik();
    println!(
        "tolerance {} cm, at most {} iterations a frame",
        config.tolerance, config.max_iterations
    );
    for clip in &clips {
        let positions = MappedClip::read(clip, None)
            .unwrap_or_else(|e| panic!("{clip}: {e}"))
            .positions_60fps();
        let body = Body::measure_median(&positions);
        let start = Instant::now();
        let (_, reports) = fit_body(&body, &positions, &[1.0; JOINT_COUNT], config);
        let seconds = start.elapsed().as_secs_f64();
        if std::env::var("IK_TRACE").is_ok() {
            for (f, r) in reports.iter().enumerate().step_by(50) {
                eprintln!("frame {f}: {r:?}");
            }
        }
        // Frame 0 starts from the T-pose; the figure that matters is the warm-started rest.
        let warm = &reports[1..];
        let iterations: usize = warm.iter().map(|r| r.iterations).sum();
        let max_iterations = warm.iter().map(|r| r.iterations).max().unwrap_or(0);
        let converged = warm.iter().filter(|r| r.converged).count();
        let worst = warm.iter().map(|r| r.max_error).fold(0.0, f64::max);
        let mean_residual = warm.iter().map(|r| r.residual).sum::<f64>() / warm.len() as f64;
        println!(
            "{clip}\n  {} frames: {:.1} us per frame, {:.2} iterations a frame (max {max_iterations}), \
             frame 0 from the T-pose {} iterations; converged {:.1}%, mean residual {mean_residual:.2e} cm, \
             worst joint {worst:.3} cm",
            reports.len(),
            seconds / reports.len() as f64 * 1e6,
            iterations as f64 / warm.len() as f64,
            reports[0].iterations,
            100.0 * converged as f64 / warm.len() as f64,
        );
    }
}
