//! Minimizing the objective over one window's latent code.

use std::time::Instant;

use argmin::core::{Executor, IterState, State, TerminationReason};
use argmin::solver::conjugategradient::NonlinearConjugateGradient;
use argmin::solver::conjugategradient::beta::PolakRibiere;
use argmin::solver::gradientdescent::SteepestDescent;
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use mocap_nn::Scalar;

use crate::objective::{ObjectiveWeights, Terms};
use crate::problem::LatentProblem;

/// The minimizer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solver {
    /// argmin's L-BFGS with More-Thuente line search (the paper's choice).
    Lbfgs {
        /// Correction pairs kept.
        memory: usize,
    },
    /// argmin's nonlinear conjugate gradient (Polak-Ribière, restarted when not descending)
    /// with More-Thuente line search.
    ConjugateGradient,
    /// argmin's steepest descent with More-Thuente line search.
    SteepestDescent,
    /// Plain Adam, one gradient per step (Holden et al. 2016 used 100 steps).
    Adam {
        /// Step size.
        learning_rate: f64,
    },
}

impl Default for Solver {
    fn default() -> Self {
        Solver::Lbfgs { memory: 10 }
    }
}

/// Where the latent code starts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LatentInit {
    /// The dense layer's output for (X, Z): the network's own latent code.
    #[default]
    Forward,
    /// The latent code of the first prediction, re-encoded with Z (the paper's "project back").
    ProjectBack,
}

/// What the trajectory term holds the root's velocities to.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum TrajectoryReference {
    /// The network's first answer Ỹ (the paper).
    #[default]
    Prediction,
    /// The source's root velocities with the horizontal ones scaled by the mean leg ratio
    /// (the baseline's trajectory).
    Source,
    /// The guide's ([`crate::Inputs::guide`]), and the feet held on the guide's path: the
    /// path the result will travel when it is placed on the guide's (not in the paper;
    /// ARCHITECTURE.md). Without a guide, as [`TrajectoryReference::Prediction`].
    Guide,
}

/// How to optimize.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimizeOptions {
    /// The minimizer.
    pub solver: Solver,
    /// Iteration limit (line-search iterations count as one).
    pub max_iterations: u64,
    /// Stop when the gradient's norm falls below this (argmin's solvers).
    pub gradient_tolerance: f64,
    /// Stop when the cost changes by less than this between iterations (L-BFGS).
    pub cost_tolerance: f64,
    /// Term weights.
    pub weights: ObjectiveWeights,
    /// Start of the latent code.
    pub init: LatentInit,
    /// What the trajectory term follows.
    pub trajectory: TrajectoryReference,
}

impl Default for OptimizeOptions {
    fn default() -> Self {
        OptimizeOptions {
            solver: Solver::default(),
            max_iterations: 100,
            gradient_tolerance: 1e-8,
            cost_tolerance: 1e-10,
            weights: ObjectiveWeights::default(),
            init: LatentInit::default(),
            trajectory: TrajectoryReference::default(),
        }
    }
}

/// What an optimization did.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The objective's terms at the start.
    pub before: Terms,
    /// The objective's terms at the result.
    pub after: Terms,
    /// Iterations taken.
    pub iterations: u64,
    /// Cost evaluations the solver asked for.
    pub cost_evaluations: u64,
    /// Gradient evaluations the solver asked for.
    pub gradient_evaluations: u64,
    /// Decoder passes (forward and backward) actually run: a cost and a gradient at the same
    /// point share one.
    pub decoder_passes: u64,
    /// Why it stopped.
    pub stopped: String,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Why an optimization could not run.
#[derive(Debug, thiserror::Error)]
#[error("latent optimization failed: {0}")]
pub struct OptimizeError(pub(crate) String);

/// Minimizes `problem` from `initial`; returns the best latent code found and the report.
pub fn optimize_latent<T: Scalar>(
    problem: &LatentProblem<'_, T>,
    initial: Vec<f64>,
    options: &OptimizeOptions,
) -> Result<(Vec<f64>, Report), OptimizeError> {
    let start = Instant::now();
    let passes_before = problem.decoder_passes();
    let (before, _) = problem.evaluate(&initial);
    let failed = |e: argmin::core::Error| OptimizeError(e.to_string());
    let line_search = || MoreThuenteLineSearch::new();
    let (best, iterations, counts, stopped) = match options.solver {
        Solver::Adam { learning_rate } => {
            let (best, iterations) = adam(problem, initial, learning_rate, options.max_iterations);
            (
                best,
                iterations,
                (iterations, iterations),
                "iteration limit".to_string(),
            )
        }
        Solver::Lbfgs { memory } => {
            let solver = LBFGS::new(line_search(), memory)
                .with_tolerance_grad(options.gradient_tolerance)
                .and_then(|s| s.with_tolerance_cost(options.cost_tolerance))
                .map_err(failed)?;
            run_argmin(problem, solver, initial, options.max_iterations)?
        }
        Solver::ConjugateGradient => {
            let solver = NonlinearConjugateGradient::new(line_search(), PolakRibiere::new())
                .restart_orthogonality(0.1);
            run_argmin(problem, solver, initial, options.max_iterations)?
        }
        Solver::SteepestDescent => run_argmin(
            problem,
            SteepestDescent::new(line_search()),
            initial,
            options.max_iterations,
        )?,
    };
    let (after, _) = problem.evaluate(&best);
    let report = Report {
        before,
        after,
        iterations,
        cost_evaluations: counts.0,
        gradient_evaluations: counts.1,
        decoder_passes: problem.decoder_passes() - passes_before,
        stopped,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok((best, report))
}

type Summary = (Vec<f64>, u64, (u64, u64), String);

/// The state argmin's first-order solvers keep for this problem.
type LatentState = IterState<Vec<f64>, Vec<f64>, (), (), (), f64>;

/// Runs one of argmin's solvers from `initial` for at most `max_iterations`.
fn run_argmin<'p, 'm, T: Scalar, S>(
    problem: &'p LatentProblem<'m, T>,
    solver: S,
    initial: Vec<f64>,
    max_iterations: u64,
) -> Result<Summary, OptimizeError>
where
    S: argmin::core::Solver<&'p LatentProblem<'m, T>, LatentState>,
{
    let result = Executor::new(problem, solver)
        .configure(|s| s.param(initial.clone()).max_iters(max_iterations))
        .run()
        .map_err(|e| OptimizeError(e.to_string()))?;
    Ok(summarize(result.state(), initial))
}

fn summarize<S: State<Param = Vec<f64>>>(state: &S, initial: Vec<f64>) -> Summary {
    let counts = state.get_func_counts();
    let count = |key: &str| counts.get(key).copied().unwrap_or(0);
    let stopped = match state.get_termination_reason() {
        Some(TerminationReason::SolverExit(why)) => why.clone(),
        Some(reason) => reason.text().to_string(),
        None => "not terminated".to_string(),
    };
    (
        state.get_best_param().cloned().unwrap_or(initial),
        state.get_iter(),
        (count("cost_count"), count("gradient_count")),
        stopped,
    )
}

/// Plain Adam (betas 0.9 / 0.999), keeping the best point seen.
fn adam<T: Scalar>(
    problem: &LatentProblem<'_, T>,
    mut x: Vec<f64>,
    learning_rate: f64,
    steps: u64,
) -> (Vec<f64>, u64) {
    let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8);
    let mut m = vec![0.0; x.len()];
    let mut v = vec![0.0; x.len()];
    let mut best = (f64::INFINITY, x.clone());
    for step in 1..=steps {
        let (terms, g) = problem.evaluate(&x);
        if terms.total < best.0 {
            best = (terms.total, x.clone());
        }
        let (c1, c2) = (1.0 - b1.powi(step as i32), 1.0 - b2.powi(step as i32));
        for i in 0..x.len() {
            m[i] = b1 * m[i] + (1.0 - b1) * g[i];
            v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
            x[i] -= learning_rate * (m[i] / c1) / ((v[i] / c2).sqrt() + eps);
        }
    }
    let (terms, _) = problem.evaluate(&x);
    if terms.total < best.0 {
        best = (terms.total, x);
    }
    (best.1, steps)
}
