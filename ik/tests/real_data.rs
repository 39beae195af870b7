//! Full-body IK on real clips: the canonical body, sized as the clip's rig, follows every
//! canonical joint frame by frame (`fit_body`, warm-started from the previous frame).

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_ik::{fit_body, fitting_ik};
use mocap_skeleton::{Body, JOINT_COUNT, MappedClip};

struct Outcome {
    converged: f64,
    mean_residual: f64,
    worst: f64,
}

fn follow(path: &std::path::Path, frames: usize) -> Outcome {
    let positions = MappedClip::read(path, None).unwrap().positions_60fps();
    let positions = &positions[..frames.min(positions.len())];
    let body = Body::measure_median(positions);
    let skeleton = body.skeleton();
    let (solved, reports) = fit_body(&body, positions, &[1.0; JOINT_COUNT], fitting_ik());
    // Bones keep the body's lengths exactly, whatever IK did.
    for (f, world) in solved.world_positions().iter().enumerate() {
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
    Outcome {
        converged: reports.iter().filter(|r| r.converged).count() as f64 / reports.len() as f64,
        mean_residual: reports.iter().map(|r| r.residual).sum::<f64>() / reports.len() as f64,
        worst: reports.iter().map(|r| r.max_error).fold(0.0, f64::max),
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
