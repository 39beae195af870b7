//! Full-body IK on real clips: the canonical body, sized as the clip's rig, follows every
//! canonical joint frame by frame (`fit_body`, warm-started from the previous frame). How
//! near it came is measured here by forward kinematics of the solved motion, not taken from
//! the solver's own report.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_ik::{fit_body, fitting_ik};
use mocap_skeleton::{Body, JOINT_COUNT, MappedClip, SKELETON_INDEX};

/// Distances between the solved body's canonical joints (by FK) and their targets.
struct Outcome {
    /// Share of frames whose every joint is within the solver's tolerance.
    converged: f64,
    /// Mean over frames of the frame's root-mean-square distance, cm.
    mean_residual: f64,
    /// The largest distance of any joint on any frame, cm.
    worst: f64,
}

fn follow(path: &std::path::Path, frames: usize) -> Outcome {
    let positions = MappedClip::read(path, None).unwrap().positions_60fps();
    let positions = &positions[..frames.min(positions.len())];
    let body = Body::measure_median(positions);
    let skeleton = body.skeleton();
    let config = fitting_ik();
    let (solved, reports) = fit_body(&body, positions, &[1.0; JOINT_COUNT], config);
    assert_eq!(reports.len(), positions.len());
    let world = solved.world_positions();
    assert_eq!(world.len(), positions.len());
    // Bones keep the body's lengths exactly, whatever IK did.
    for (f, world) in world.iter().enumerate() {
        for j in 1..skeleton.len() {
            let p = skeleton.parents()[j].unwrap();
            let (l, rest) = ((world[j] - world[p]).norm(), skeleton.offsets()[j].norm());
            assert!(
                (l - rest).abs() <= 1e-9 * rest.max(1.0),
                "{}: frame {f} bone {j}",
                path.display()
            );
        }
    }
    let (mut converged, mut residuals, mut worst) = (0, 0.0, 0.0_f64);
    for ((solved, targets), report) in world.iter().zip(positions).zip(&reports) {
        let distances: Vec<f64> = (0..JOINT_COUNT)
            .map(|j| (solved[SKELETON_INDEX[j]] - targets[j]).norm())
            .collect();
        let frame_worst = distances.iter().copied().fold(0.0, f64::max);
        // And the solver reports what it reached.
        assert!(
            (report.max_error - frame_worst).abs() <= 1e-9 * frame_worst.max(1.0),
            "{}: the solver reports {} cm, FK measures {frame_worst} cm",
            path.display(),
            report.max_error
        );
        // The solver's tolerance, with room for the rounding of FK run again.
        converged += usize::from(frame_worst <= config.tolerance * (1.0 + 1e-6));
        residuals += (distances.iter().map(|d| d * d).sum::<f64>() / JOINT_COUNT as f64).sqrt();
        worst = worst.max(frame_worst);
    }
    let frames = positions.len() as f64;
    Outcome {
        converged: converged as f64 / frames,
        mean_residual: residuals / frames,
        worst,
    }
}

#[test]
fn the_canonical_body_follows_real_clips() {
    let Some(data) = mocap_data::mocap_data("the_canonical_body_follows_real_clips") else {
        return;
    };
    // Rigs whose canonical bones keep their lengths (CMU) are reached to the tolerance.
    for clip in [
        "cmu31/pfnn_holden/LocomotionFlat04_000.bvh",
        "cmu21/content/dance.bvh",
        "cmu31/xia_holden/angry_13_000.bvh",
    ] {
        let outcome = follow(&data.join(clip), 400);
        eprintln!(
            "{clip}: converged {:.3}, mean residual {:.2e} cm, worst {:.2e} cm",
            outcome.converged, outcome.mean_residual, outcome.worst
        );
        assert!(
            outcome.converged >= 0.99,
            "{clip}: converged on {:.3} of frames",
            outcome.converged
        );
        assert!(
            outcome.worst < 0.01,
            "{clip}: worst joint {} cm off",
            outcome.worst
        );
    }
    // Bandai's clavicle lies between Chest and UpperArm, so the shoulder link's length moves
    // with the pose and no fixed body matches it exactly: the residual stays small.
    let outcome = follow(&data.join("fixtures/bandai22_walk_happy_002.bvh"), 400);
    eprintln!(
        "bandai: converged {:.3}, mean residual {:.2e} cm, worst {:.2e} cm",
        outcome.converged, outcome.mean_residual, outcome.worst
    );
    assert!(
        outcome.mean_residual < 0.2 && outcome.worst < 1.0,
        "bandai: {} cm mean, {} cm worst",
        outcome.mean_residual,
        outcome.worst
    );
}
