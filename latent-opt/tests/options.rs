//! Each option of the optimizer does what its documentation says, checked from outside: every
//! solver lowers the objective from the same start; the start is the network's own answer
//! (or, with project back, the network run again on that answer); the trajectory term holds
//! the root to the first answer's velocities (or the source's, scaled by the legs).

mod common;

use common::{moving_stats, moving_tpose, tiny};
use mocap_latent_opt::{
    Inputs, KinematicObjective, LatentInit, OptimizeOptions, Solver, TrajectoryReference,
    WindowResult, retarget_window,
};
use mocap_nn::{FeatureStats, Model, ModelConfig, Tape};
use mocap_skeleton::{
    Body, FEATURE_COUNT, FeatureFrame, Ratios, VELOCITY_X, VELOCITY_Z, YAW_VELOCITY, features,
    symmetric_ratios,
};
use ndarray::{ArrayD, IxDyn};

/// Wide enough that no seed's random weights leave a layer dead (at widths 3, 4, 5 some do:
/// the output then ignores the input and the latent code).
fn config() -> ModelConfig {
    ModelConfig {
        frames: 16,
        widths: [8, 12, 16],
        ..tiny()
    }
}

/// A window of the moving T-pose on the reference body, with the right foot in contact.
fn source() -> (Vec<FeatureFrame>, Vec<[bool; 4]>) {
    let frames = config().frames;
    let source = features(&moving_tpose(&Body::reference(), frames));
    (source, vec![[false, false, true, true]; frames])
}

/// The whole network run once on `x` (features, not standardized), as a user of mocap-nn
/// runs it: standardize, encode and decode on one tape, de-standardize.
fn predict(
    model: &Model<f64>,
    stats: &FeatureStats,
    x: &[FeatureFrame],
    ratios: &Ratios,
) -> Vec<FeatureFrame> {
    let values = x
        .iter()
        .flat_map(|f| {
            (0..FEATURE_COUNT)
                .map(|c| (f[c] - f64::from(stats.x_mean[c])) / f64::from(stats.x_std[c]))
        })
        .collect();
    let x = ArrayD::from_shape_vec(IxDyn(&[1, x.len(), FEATURE_COUNT]), values).unwrap();
    let z = ArrayD::from_shape_vec(IxDyn(&[1, 5]), ratios.to_vec()).unwrap();
    let mut tape = Tape::new();
    let vars = model.record(&mut tape, false);
    let (x, z) = (tape.input(x, false), tape.input(z, false));
    let (_, y) = model.forward(&mut tape, &vars, x, z);
    let y = tape.value(y);
    (0..y.shape()[1])
        .map(|t| {
            std::array::from_fn(|c| {
                y[[0, t, c]] * f64::from(stats.y_std[c]) + f64::from(stats.y_mean[c])
            })
        })
        .collect()
}

fn root_velocities(frames: &[FeatureFrame]) -> Vec<[f64; 3]> {
    frames
        .iter()
        .map(|f| [f[VELOCITY_X], f[VELOCITY_Z], f[YAW_VELOCITY]])
        .collect()
}

/// The objective as its documentation states it for these contacts, body and reference.
fn objective(
    contacts: &[[bool; 4]],
    ratios: &Ratios,
    reference_velocities: Vec<[f64; 3]>,
) -> KinematicObjective {
    KinematicObjective {
        bone_lengths: *Body::reference().scaled(ratios).lengths(),
        contacts: contacts.to_vec(),
        reference_velocities,
        reference_pose: Vec::new(),
        path: Vec::new(),
        weights: OptimizeOptions::default().weights,
    }
}

fn run(model: &Model<f64>, ratios: &Ratios, options: &OptimizeOptions) -> WindowResult {
    let (source, contacts) = source();
    retarget_window(
        model,
        &moving_stats(),
        Inputs::new(&source, &contacts),
        ratios,
        options,
    )
    .unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn every_solver_lowers_the_objective_from_the_networks_answer() {
    let ratios = symmetric_ratios(0.8, 1.3, 1.1);
    let (source, contacts) = source();
    let solvers = [
        Solver::Lbfgs { memory: 10 },
        Solver::ConjugateGradient,
        Solver::SteepestDescent,
        Solver::Adam {
            learning_rate: 0.01,
        },
    ];
    for seed in 0..3 {
        let model = Model::<f64>::new(config(), seed);
        let first = predict(&model, &moving_stats(), &source, &ratios);
        let measure = objective(&contacts, &ratios, root_velocities(&first));
        let start = measure.evaluate(&first);
        // The start is the network's answer, so the trajectory term starts at zero.
        assert!(start.trajectory < 1e-20, "{start:?}");
        for solver in solvers {
            let options = OptimizeOptions {
                solver,
                max_iterations: 20,
                ..OptimizeOptions::default()
            };
            let result = run(&model, &ratios, &options);
            let what = format!("seed {seed}, {solver:?}");
            for (a, b) in result.first.iter().zip(&first) {
                assert!(
                    a.iter().zip(b).all(|(x, y)| close(*x, *y)),
                    "{what}: first answer"
                );
            }
            let (before, after) = (&result.report.before, &result.report.after);
            assert!(
                close(before.total, start.total),
                "{what}: {before:?} vs {start:?}"
            );
            // What the report says of the result is the objective of the features returned.
            let end = measure.evaluate(&result.optimized);
            assert!(
                close(after.total, end.total),
                "{what}: {after:?} vs {end:?}"
            );
            assert!(
                end.total < 0.9 * start.total,
                "{what}: objective {} -> {}",
                start.total,
                end.total
            );
            assert!(result.report.iterations >= 1, "{what}");
        }
    }
}

#[test]
fn project_back_starts_from_the_network_run_again_on_its_first_answer() {
    let ratios = symmetric_ratios(1.2, 0.9, 1.0);
    let (source, contacts) = source();
    let stats = moving_stats();
    for seed in 0..3 {
        let model = Model::<f64>::new(config(), seed);
        let first = predict(&model, &stats, &source, &ratios);
        let again = predict(&model, &stats, &first, &ratios);
        let measure = objective(&contacts, &ratios, root_velocities(&first));
        let options = OptimizeOptions {
            init: LatentInit::ProjectBack,
            max_iterations: 10,
            ..OptimizeOptions::default()
        };
        let result = run(&model, &ratios, &options);
        let start = measure.evaluate(&again);
        let before = &result.report.before;
        assert!(
            close(before.total, start.total),
            "seed {seed}: {before:?} vs {start:?}"
        );
        assert!(close(before.trajectory, start.trajectory), "seed {seed}");
        // Not the forward start: the re-encoded answer differs from the first one.
        assert!(start.trajectory > 1e-6, "seed {seed}: {start:?}");
        assert!(result.report.after.total < before.total, "seed {seed}");
    }
}

#[test]
fn the_source_trajectory_holds_the_root_to_the_source_scaled_by_the_legs() {
    let ratios = symmetric_ratios(1.0, 1.4, 1.0);
    let (source, contacts) = source();
    let model = Model::<f64>::new(config(), 7);
    let first = predict(&model, &moving_stats(), &source, &ratios);
    let scaled: Vec<[f64; 3]> = root_velocities(&source)
        .iter()
        .map(|[x, z, yaw]| [1.4 * x, 1.4 * z, *yaw])
        .collect();
    let follow_source = objective(&contacts, &ratios, scaled);
    let follow_first = objective(&contacts, &ratios, root_velocities(&first));
    for (trajectory, measure) in [
        (TrajectoryReference::Source, &follow_source),
        (TrajectoryReference::Prediction, &follow_first),
    ] {
        let options = OptimizeOptions {
            trajectory,
            max_iterations: 20,
            ..OptimizeOptions::default()
        };
        let result = run(&model, &ratios, &options);
        let (start, end) = (
            measure.evaluate(&first),
            measure.evaluate(&result.optimized),
        );
        assert!(
            close(result.report.before.total, start.total),
            "{trajectory:?}"
        );
        assert!(
            close(result.report.after.total, end.total),
            "{trajectory:?}"
        );
    }
    // The untrained network's root does not move as the source does: following the source
    // starts with a trajectory term to remove.
    assert!(follow_source.evaluate(&first).trajectory > 1e-3);
}

#[test]
fn a_guide_is_stayed_near_and_its_path_walked() {
    let ratios = symmetric_ratios(0.9, 1.2, 1.0);
    let (source, contacts) = source();
    let model = Model::<f64>::new(config(), 3);
    let first = predict(&model, &moving_stats(), &source, &ratios);
    // The guide: the reference body walking another way, scaled (any motion will do).
    let guide: Vec<FeatureFrame> = source
        .iter()
        .map(|f| std::array::from_fn(|c| if c < 66 { 1.1 * f[c] } else { -f[c] }))
        .collect();
    let options = OptimizeOptions {
        trajectory: TrajectoryReference::Guide,
        weights: mocap_latent_opt::ObjectiveWeights {
            pose: 2.0,
            ..OptimizeOptions::default().weights
        },
        max_iterations: 20,
        ..OptimizeOptions::default()
    };
    let guided = retarget_window(
        &model,
        &moving_stats(),
        Inputs::new(&source, &contacts).with_guide(&guide),
        &ratios,
        &options,
    )
    .unwrap();
    // What the report says is the objective with the guide's pose, velocities and path.
    let measure = KinematicObjective {
        reference_pose: guide.clone(),
        path: root_velocities(&guide),
        weights: options.weights,
        ..objective(&contacts, &ratios, root_velocities(&guide))
    };
    let (start, end) = (
        measure.evaluate(&first),
        measure.evaluate(&guided.optimized),
    );
    assert!(close(guided.report.before.total, start.total));
    assert!(close(guided.report.after.total, end.total));
    // Without a guide the same options are the paper's objective with no pose term.
    let alone = run(&model, &ratios, &options);
    assert!(
        alone.report.after.pose.abs() < f64::MIN_POSITIVE,
        "no pose term"
    );
    // The guided answer comes nearer the guide's pose than the network's first answer was,
    // and than the answer optimized without it.
    let unguided = measure.evaluate(&alone.optimized).pose;
    assert!(end.pose < start.pose, "{} -> {}", start.pose, end.pose);
    assert!(end.pose < unguided, "{} against {unguided}", end.pose);
    let paper = objective(&contacts, &ratios, root_velocities(&first));
    assert!(close(
        alone.report.before.total,
        paper.evaluate(&first).total
    ));
}
