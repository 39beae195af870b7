//! The objective: its gradient equals central differences (alone and through a decoder), and
//! each term vanishes on a motion that meets its constraint.

mod common;

use common::{moving_stats, moving_tpose, tiny};
use mocap_latent_opt::{
    Inputs, KinematicObjective, LatentProblem, ObjectiveWeights, OptimizeOptions, retarget_clip,
    window_starts,
};
use mocap_nn::{Model, ModelConfig, Rng};
use mocap_skeleton::nalgebra::Vector3;
use mocap_skeleton::{
    Body, FEATURE_COUNT, FeatureFrame, features, positions_from_features, symmetric_ratios,
};

fn random_features(rng: &mut Rng, frames: usize) -> Vec<FeatureFrame> {
    (0..frames)
        .map(|_| {
            std::array::from_fn(|c| match c {
                66 | 67 => rng.normal(),
                68 => 0.05 * rng.normal(),
                // Heights near the floor, so that some feet are under it.
                _ if c % 3 == 1 => 2.0 * rng.normal(),
                _ => 20.0 * rng.normal(),
            })
        })
        .collect()
}

fn random_objective(rng: &mut Rng, frames: usize) -> KinematicObjective {
    KinematicObjective {
        bone_lengths: std::array::from_fn(|j| {
            if j == 0 {
                0.0
            } else {
                rng.uniform_in(5.0, 40.0)
            }
        }),
        contacts: (0..frames)
            .map(|_| std::array::from_fn(|_| rng.uniform() < 0.5))
            .collect(),
        reference_velocities: random_velocities(rng, frames),
        reference_pose: random_features(rng, frames),
        path: Vec::new(),
        weights: ObjectiveWeights {
            pose: 0.7,
            ..ObjectiveWeights::default()
        },
    }
}

fn random_velocities(rng: &mut Rng, frames: usize) -> Vec<[f64; 3]> {
    (0..frames)
        .map(|_| [rng.normal(), rng.normal(), 0.05 * rng.normal()])
        .collect()
}

/// The largest difference between `objective`'s gradient at `features` and central
/// differences of its total, relative to the largest of those.
fn gradient_error(objective: &KinematicObjective, features: &[FeatureFrame]) -> f64 {
    let (_, gradient) = objective.evaluate_with_gradient(features);
    let h = 1e-6;
    let (mut worst, mut scale) = (0.0f64, 1e-12f64);
    for t in 0..features.len() {
        for c in 0..FEATURE_COUNT {
            let mut plus = features.to_vec();
            plus[t][c] += h;
            let mut minus = features.to_vec();
            minus[t][c] -= h;
            let numeric =
                (objective.evaluate(&plus).total - objective.evaluate(&minus).total) / (2.0 * h);
            worst = worst.max((numeric - gradient[t][c]).abs());
            scale = scale.max(numeric.abs());
        }
    }
    worst / scale
}

#[test]
fn the_objective_gradient_equals_central_differences() {
    for seed in 0..3 {
        let mut rng = Rng::new(seed);
        let frames = 12;
        let objective = random_objective(&mut rng, frames);
        let features = random_features(&mut rng, frames);
        let terms = objective.evaluate(&features);
        assert!(terms.bones > 0.0 && terms.contacts > 0.0 && terms.trajectory > 0.0);
        assert!(terms.pose > 0.0);
        let error = gradient_error(&objective, &features);
        assert!(error < 1e-6, "seed {seed}: relative error {error:.2e}");
        // The feet on a given path instead of their own.
        let on_path = KinematicObjective {
            path: random_velocities(&mut rng, frames),
            ..objective
        };
        let error = gradient_error(&on_path, &features);
        assert!(
            error < 1e-6,
            "seed {seed}, given path: relative error {error:.2e}"
        );
    }
}

#[test]
fn on_a_given_path_the_velocities_move_no_foot() {
    let mut rng = Rng::new(7);
    let frames = 10;
    let objective = KinematicObjective {
        path: random_velocities(&mut rng, frames),
        ..random_objective(&mut rng, frames)
    };
    let features = random_features(&mut rng, frames);
    let (_, gradient) = objective.evaluate_with_gradient(&features);
    // Only the trajectory term reads the velocities then.
    for (t, g) in gradient.iter().enumerate() {
        for (k, c) in [66, 67, 68].into_iter().enumerate() {
            let trajectory = objective.weights.trajectory
                * 2.0
                * (features[t][c] - objective.reference_velocities[t][k])
                / frames as f64;
            assert!((g[c] - trajectory).abs() < 1e-12, "frame {t}, channel {c}");
        }
    }
    // And a motion's own velocities given as its path change nothing.
    let own = KinematicObjective {
        path: features.iter().map(|f| [f[66], f[67], f[68]]).collect(),
        ..objective.clone()
    };
    let free = KinematicObjective {
        path: Vec::new(),
        ..objective
    };
    let (a, b) = (own.evaluate(&features), free.evaluate(&features));
    assert!(
        (a.contacts - b.contacts).abs() < 1e-9 * b.contacts.max(1.0),
        "{a:?} {b:?}"
    );
}

#[test]
fn the_latent_gradient_through_the_frozen_decoder_equals_central_differences() {
    let mut rng = Rng::new(11);
    let model = Model::<f64>::new(tiny(), 3);
    let objective = random_objective(&mut rng, 8);
    let y_mean: Vec<f32> = (0..FEATURE_COUNT).map(|_| rng.normal() as f32).collect();
    let y_std: Vec<f32> = (0..FEATURE_COUNT)
        .map(|_| rng.uniform_in(1.0, 20.0) as f32)
        .collect();
    let problem = LatentProblem::new(&model, objective, &y_mean, &y_std);
    let latent: Vec<f64> = (0..problem.latent_len()).map(|_| rng.normal()).collect();
    let (_, gradient) = problem.evaluate(&latent);
    let h = 1e-6;
    let (mut worst, mut scale) = (0.0f64, 1e-12f64);
    for i in 0..latent.len() {
        let mut plus = latent.clone();
        plus[i] += h;
        let mut minus = latent.clone();
        minus[i] -= h;
        let numeric =
            (problem.evaluate(&plus).0.total - problem.evaluate(&minus).0.total) / (2.0 * h);
        worst = worst.max((numeric - gradient[i]).abs());
        scale = scale.max(numeric.abs());
    }
    assert!(worst / scale < 1e-6, "relative error {:.2e}", worst / scale);
}

#[test]
fn each_term_vanishes_where_its_constraint_holds() {
    let ratios = symmetric_ratios(0.8, 1.3, 1.1);
    let body = Body::reference().scaled(&ratios);
    let frames = 30;
    let moving = features(&moving_tpose(&body, frames));
    let own_velocities: Vec<[f64; 3]> = moving.iter().map(|f| [f[66], f[67], f[68]]).collect();
    let objective = KinematicObjective {
        bone_lengths: *body.lengths(),
        contacts: vec![[false; 4]; frames],
        reference_velocities: own_velocities,
        reference_pose: moving.clone(),
        path: Vec::new(),
        weights: ObjectiveWeights {
            pose: 1.0,
            ..ObjectiveWeights::default()
        },
    };
    let terms = objective.evaluate(&moving);
    assert!(terms.bones < 1e-18, "bones {}", terms.bones);
    assert!(terms.pose < 1e-24, "pose {}", terms.pose);
    // Another pose is seen: every joint 2 cm higher is 4 cm² away.
    let higher: Vec<FeatureFrame> = moving
        .iter()
        .map(|f| std::array::from_fn(|c| f[c] + if c < 66 && c % 3 == 1 { 2.0 } else { 0.0 }))
        .collect();
    let pose = objective.evaluate(&higher).pose;
    assert!((pose - 4.0).abs() < 1e-9, "pose {pose}");
    assert!(terms.trajectory < 1e-24, "trajectory {}", terms.trajectory);
    assert!(
        terms.contacts < 1e-24,
        "no contacts, above the floor: {}",
        terms.contacts
    );
    // The same motion with feet in contact slides them: the term sees it.
    let sliding = KinematicObjective {
        contacts: vec![[true; 4]; frames],
        ..objective.clone()
    };
    assert!(sliding.evaluate(&moving).contacts > 0.1);
    // Standing still with the feet in contact: zero.
    let still = features(&vec![
        body.tpose().map(|p| p + Vector3::new(0.0, 100.0, 0.0));
        frames
    ]);
    let standing = KinematicObjective {
        reference_velocities: vec![[0.0; 3]; frames],
        ..sliding.clone()
    };
    let terms = standing.evaluate(&still);
    assert!(
        terms.contacts < 1e-20 && terms.trajectory < 1e-20,
        "{terms:?}"
    );
    // Another body's bones are seen as wrong.
    let other = KinematicObjective {
        bone_lengths: *Body::reference().lengths(),
        ..objective
    };
    assert!(other.evaluate(&moving).bones > 1.0);
}

#[test]
fn windows_cover_the_clip_every_half_window() {
    assert_eq!(window_starts(100, 240), vec![0]);
    assert_eq!(window_starts(240, 240), vec![0]);
    assert_eq!(window_starts(600, 240), vec![0, 120, 240, 360]);
    assert_eq!(window_starts(610, 240), vec![0, 120, 240, 360, 370]);
}

#[test]
fn a_long_clip_has_no_seam_where_windows_meet() {
    let config = ModelConfig {
        frames: 16,
        ..tiny()
    };
    let model = Model::<f64>::new(config, 5);
    let stats = moving_stats();
    let body = Body::reference();
    let frames = 45;
    let source = features(&moving_tpose(&body, frames));
    let contacts = vec![[false, false, true, true]; frames];
    let options = OptimizeOptions {
        max_iterations: 15,
        ..OptimizeOptions::default()
    };
    let result = retarget_clip(
        &model,
        &stats,
        Inputs::new(&source, &contacts),
        &symmetric_ratios(1.0, 1.0, 1.0),
        &options,
        &|| (),
    )
    .unwrap();
    assert_eq!(result.optimized.len(), frames);
    assert_eq!(result.window_starts, vec![0, 8, 16, 24, 29]);
    // Each window alone jumps where it is cut; the blend must not: the largest change of
    // any position or velocity from one frame to the next is no larger at window edges than
    // anywhere inside the clip.
    let (positions, _) = positions_from_features(&result.optimized);
    let step = |t: usize| {
        let p = positions[t]
            .iter()
            .zip(&positions[t + 1])
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        let v = (66..69)
            .map(|c| (result.optimized[t][c] - result.optimized[t + 1][c]).abs())
            .fold(0.0, f64::max);
        (p, v)
    };
    let edges: Vec<usize> = result
        .window_starts
        .iter()
        .flat_map(|&s| [s.saturating_sub(1), s + 15])
        .filter(|&t| t + 1 < frames && t > 0)
        .collect();
    let inside_max = (0..frames - 1)
        .filter(|t| !edges.contains(t))
        .map(step)
        .fold((0.0f64, 0.0f64), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    for &t in &edges {
        let (p, v) = step(t);
        assert!(
            p <= inside_max.0 * 1.5 + 1e-9,
            "position jump {p} at frame {t}, elsewhere at most {}",
            inside_max.0
        );
        assert!(
            v <= inside_max.1 * 1.5 + 1e-9,
            "velocity jump {v} at frame {t}, elsewhere at most {}",
            inside_max.1
        );
    }
}
