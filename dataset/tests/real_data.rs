//! Normalization and augmentation on real clips: what already holds.
//!
//! Contact feet and the floor are not yet held to the dataset issue's bounds (0.5 cm a frame,
//! 0.1 cm); `cargo run --release -p mocap-dataset --example baseline_report` prints where
//! they stand.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_dataset::{augment, canonical_positions, fitting_ik, leg_ik, normalize};
use mocap_io::Bvh;
use mocap_skeleton::{
    Body, JOINT_COUNT, JointMap, Motion, PARENTS, Positions, Skeleton, foot_contacts, joint,
    symmetric_ratios,
};

fn clip_positions(path: &std::path::Path, frames: usize) -> Vec<Positions> {
    let bvh = Bvh::read_file(path).unwrap();
    let file_skeleton = Skeleton::from_bvh(&bvh, 1.0).unwrap();
    let map = JointMap::guess(&file_skeleton).unwrap();
    let motion = Motion::from_bvh(&bvh, map.unit_for(&file_skeleton))
        .unwrap()
        .resample(60.0);
    let positions = map
        .resolve(motion.skeleton())
        .unwrap()
        .motion_positions(&motion);
    positions[..frames.min(positions.len())].to_vec()
}

fn assert_body_lengths(positions: &[Positions], body: &Body, what: &str) {
    for (f, p) in positions.iter().enumerate() {
        for child in 1..JOINT_COUNT {
            let parent = PARENTS[child].unwrap();
            let (l, want) = ((p[child] - p[parent]).norm(), body.length(child));
            assert!(
                (l - want).abs() <= 1e-6 * want,
                "{what}: frame {f} bone {child}: {l} vs {want}"
            );
        }
    }
}

/// (clip, mean and max distance of the normalized joints from the alpha-scaled source, cm).
/// CMU rigs are the reference's own shape; Bandai's proportions differ (its spine is 0.87 of
/// the reference's, its legs 0.95), which the reference body cannot take.
const CLIPS: [(&str, f64, f64); 3] = [
    ("cmu31/pfnn_holden/LocomotionFlat04_000.bvh", 1e-3, 1e-2),
    ("cmu21/content/walk.bvh", 1e-3, 1e-2),
    ("fixtures/bandai22_walk_happy_002.bvh", 3.0, 8.0),
];

#[test]
fn normalized_clips_have_the_reference_body_near_the_scaled_source() {
    let Some(data) = mocap_data::mocap_data("normalized_clips_have_the_reference_body") else {
        return;
    };
    let reference = Body::reference();
    for (clip, mean_bound, max_bound) in CLIPS {
        let positions = clip_positions(&data.join(clip), 400);
        let normalized =
            normalize(&positions, &reference, &[1.0; JOINT_COUNT], fitting_ik()).unwrap();
        assert_body_lengths(&normalized.positions, &reference, clip);
        let errors: Vec<f64> = normalized
            .positions
            .iter()
            .zip(&normalized.targets)
            .flat_map(|(a, b)| (0..JOINT_COUNT).map(move |j| (a[j] - b[j]).norm()))
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let max = errors.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "{clip}: alpha {:.4}, normalized vs scaled source: mean {mean:.4} cm, max {max:.4} cm",
            normalized.alpha
        );
        assert!(
            mean <= mean_bound && max <= max_bound,
            "{clip}: mean {mean} cm, max {max} cm"
        );
        // The clip stands on the floor.
        let floor = mocap_skeleton::floor_height(&normalized.positions);
        assert!(floor.abs() < 1e-9, "{clip}: floor at {floor}");
    }
}

#[test]
fn augmented_bodies_keep_their_bones_and_identity_keeps_the_upper_body() {
    let Some(data) = mocap_data::mocap_data("augmented_bodies_keep_their_bones") else {
        return;
    };
    let reference = Body::reference();
    let positions = clip_positions(&data.join("cmu21/content/walk.bvh"), 400);
    let normalized = normalize(&positions, &reference, &[1.0; JOINT_COUNT], fitting_ik()).unwrap();
    let contacts = foot_contacts(&normalized.positions);
    for ratios in [
        symmetric_ratios(0.8, 1.8, 0.8),
        symmetric_ratios(1.8, 0.8, 1.3),
        [1.3, 0.8, 1.8, 1.3, 1.0],
    ] {
        let result = augment(&normalized.motion, &contacts, &reference, &ratios, leg_ik());
        assert_body_lengths(&result.positions, &reference.scaled(&ratios), "augmented");
        assert_eq!(result.positions, canonical_positions(&result.motion));
    }
    // Ratios of one copy the motion; only the legs may move, to plant the feet.
    let same = augment(
        &normalized.motion,
        &contacts,
        &reference,
        &[1.0; 5],
        leg_ik(),
    );
    let legs = [
        joint::LEFT_LEG,
        joint::LEFT_FOOT,
        joint::LEFT_TOE,
        joint::RIGHT_LEG,
        joint::RIGHT_FOOT,
        joint::RIGHT_TOE,
    ];
    for (a, b) in same.positions.iter().zip(&normalized.positions) {
        for j in (0..JOINT_COUNT).filter(|j| !legs.contains(j)) {
            assert!((a[j] - b[j]).norm() < 1e-9, "joint {j} moved");
        }
    }
}
