//! One 240-frame window through the paper's network and 100 iterations of each solver:
//! seconds per window and decoder passes per second, on this machine.
//!
//! `cargo bench -p mocap-latent-opt --bench optimize_window [-- CHECKPOINT]` (an absolute path:
//! cargo runs benchmarks in the crate's folder)
//! Without a checkpoint the paper's model is freshly initialized (the timing is the same; the
//! loss figures then mean little). The source is a synthetic walk-like motion of the
//! reference body, so the benchmark needs no data.

use mocap_latent_opt::{Inputs, LatentInit, OptimizeOptions, Solver, retarget_window};
use mocap_nn::{Checkpoint, FeatureStats, Model, ModelConfig};
use mocap_skeleton::nalgebra::{Rotation3, Vector3};
use mocap_skeleton::{Body, FEATURE_COUNT, features, foot_contacts, joint, symmetric_ratios};

fn main() {
    let path = std::env::args().skip(1).find(|a| !a.starts_with("--"));
    let (model, stats) = match &path {
        Some(p) => {
            let c = Checkpoint::load_weights(std::path::Path::new(p)).expect("read the checkpoint");
            let stats = c.stats.expect("the checkpoint has feature statistics");
            (c.model, stats)
        }
        None => (
            Model::<f32>::new(ModelConfig::paper(), 0),
            FeatureStats {
                x_mean: vec![0.0; FEATURE_COUNT],
                x_std: vec![20.0; FEATURE_COUNT],
                y_mean: vec![0.0; FEATURE_COUNT],
                y_std: vec![20.0; FEATURE_COUNT],
            },
        ),
    };
    let frames = model.config.frames;
    // Legs swinging in the T-pose while walking forward.
    let body = Body::reference();
    let tpose = body.tpose();
    let positions: Vec<_> = (0..frames)
        .map(|t| {
            let phase = t as f64 * std::f64::consts::TAU / 60.0;
            let mut pose = tpose;
            for (hip, sign) in [(joint::LEFT_UP_LEG, 1.0), (joint::RIGHT_UP_LEG, -1.0)] {
                let swing =
                    Rotation3::from_axis_angle(&Vector3::x_axis(), 0.4 * sign * phase.sin());
                for j in hip..hip + 4 {
                    pose[j] = tpose[hip] + swing * (tpose[j] - tpose[hip]);
                }
            }
            pose.map(|p| p + Vector3::new(0.0, 0.0, 1.2 * t as f64))
        })
        .collect();
    let source = features(&positions);
    let contacts = foot_contacts(&positions);
    let ratios = symmetric_ratios(0.8, 1.3, 1.0);
    println!(
        "model {:?}, {} parameters; window of {frames} frames; {} threads",
        model.config.widths,
        model.params.count(),
        rayon::current_num_threads()
    );
    let solvers = [
        (
            "L-BFGS (m = 10), More-Thuente",
            Solver::Lbfgs { memory: 10 },
        ),
        (
            "Adam (lr 0.01)",
            Solver::Adam {
                learning_rate: 0.01,
            },
        ),
        (
            "conjugate gradient (PR), More-Thuente",
            Solver::ConjugateGradient,
        ),
        ("steepest descent, More-Thuente", Solver::SteepestDescent),
    ];
    for init in [LatentInit::Forward, LatentInit::ProjectBack] {
        for (name, solver) in solvers {
            let options = OptimizeOptions {
                solver,
                max_iterations: 100,
                gradient_tolerance: 0.0,
                cost_tolerance: 0.0,
                init,
                ..OptimizeOptions::default()
            };
            let start = std::time::Instant::now();
            let inputs = Inputs::new(&source, &contacts);
            let result =
                retarget_window(&model, &stats, inputs, &ratios, &options).expect("optimize");
            let seconds = start.elapsed().as_secs_f64();
            let r = &result.report;
            println!(
                "{init:?} / {name}: {seconds:.2} s per window ({:.2} s optimizing), {} iterations, {} decoder passes ({:.0}/s), stopped: {}; objective {:.3} -> {:.3} (bones {:.3} -> {:.3} cm², contacts {:.3} -> {:.3}, trajectory {:.4} -> {:.4})",
                r.seconds,
                r.iterations,
                r.decoder_passes,
                r.decoder_passes as f64 / r.seconds,
                r.stopped,
                r.before.total,
                r.after.total,
                r.before.bones,
                r.after.bones,
                r.before.contacts,
                r.after.contacts,
                r.before.trajectory,
                r.after.trajectory
            );
        }
    }
}
