//! The damped-least-squares solver.

use mocap_skeleton::Skeleton;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::cholesky;

/// A point of the skeleton that should reach a position: `offset` in the frame of `joint`
/// (zero for the joint itself; an End Site's or a virtual point's offset otherwise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    /// The joint carrying the point.
    pub joint: usize,
    /// The point in that joint's frame (skeleton units).
    pub offset: Vector3<f64>,
    /// Where the point should be (world, skeleton units).
    pub position: Vector3<f64>,
    /// How much this target counts (>= 0).
    pub weight: f64,
    /// Which world axes count, each 0 or 1: `(1, 1, 1)` for a point, `(1, 0, 1)` to hold a
    /// point only horizontally (a planted foot may still roll), `(0, 1, 0)` to set a height.
    pub axes: Vector3<f64>,
}

impl Target {
    /// A target for the joint itself.
    pub fn joint(joint: usize, position: Vector3<f64>, weight: f64) -> Target {
        Target {
            joint,
            offset: Vector3::zeros(),
            position,
            weight,
            axes: Vector3::new(1.0, 1.0, 1.0),
        }
    }

    /// The same target counting only the given world axes.
    pub fn on_axes(self, x: bool, y: bool, z: bool) -> Target {
        Target {
            axes: Vector3::new(
                f64::from(u8::from(x)),
                f64::from(u8::from(y)),
                f64::from(u8::from(z)),
            ),
            ..self
        }
    }
}

/// How strongly steps are damped: `(J^T W J + lambda^2 I) dq = J^T W e` (Buss 2004, eq. 11,
/// weighted).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// The same lambda at every iteration; every step is taken.
    Fixed(f64),
    /// Levenberg-Marquardt style: a step that would raise the residual is refused and retried
    /// with lambda x 4; an accepted step lowers lambda by half. So the residual never grows.
    Adaptive {
        /// Lambda of the first iteration.
        initial: f64,
        /// Lambda is never lowered below this.
        min: f64,
        /// Lambda is never raised above this; a step refused at this lambda ends the solve.
        max: f64,
    },
}

/// What a solve may do and when it stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkConfig {
    /// Damping of each step.
    pub damping: Damping,
    /// At most this many accepted steps.
    pub max_iterations: usize,
    /// Converged when every target is within this distance (skeleton units).
    pub tolerance: f64,
    /// Whether the root's translation moves too, or only rotations.
    pub move_root: bool,
}

/// How a solve went. Not converging is a result, not an error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkReport {
    /// Weighted root-mean-square distance of the points to their targets.
    pub residual: f64,
    /// The largest distance of a point to its target.
    pub max_error: f64,
    /// Accepted steps taken.
    pub iterations: usize,
    /// Whether every target ended within the tolerance.
    pub converged: bool,
}

/// A damped-least-squares IK solver for one skeleton, with its buffers, reused across solves
/// (no allocation per iteration once warmed up).
#[derive(Clone, Debug)]
pub struct IkSolver {
    skeleton: Skeleton,
    config: IkConfig,
    movable: Vec<bool>,
    // Buffers, sized on use.
    column: Vec<Option<usize>>,
    first: Vec<usize>,
    positions: Vec<Vector3<f64>>,
    world: Vec<UnitQuaternion<f64>>,
    trial_rotations: Vec<UnitQuaternion<f64>>,
    normal: Vec<f64>,
    gradient: Vec<f64>,
    step: Vec<f64>,
    factor: Vec<f64>,
    blocks: Vec<(usize, Matrix3<f64>)>,
}

impl IkSolver {
    /// A solver for `skeleton` with every joint free to rotate.
    pub fn new(skeleton: &Skeleton, config: IkConfig) -> IkSolver {
        let n = skeleton.len();
        IkSolver {
            skeleton: skeleton.clone(),
            config,
            movable: vec![true; n],
            column: vec![None; n],
            first: Vec::new(),
            positions: vec![Vector3::zeros(); n],
            world: vec![UnitQuaternion::identity(); n],
            trial_rotations: vec![UnitQuaternion::identity(); n],
            normal: Vec::new(),
            gradient: Vec::new(),
            step: Vec::new(),
            factor: Vec::new(),
            blocks: Vec::new(),
        }
    }

    /// Only these joints rotate (for example a leg's, to plant a foot); the rest keep their
    /// rotations.
    pub fn with_movable_joints(mut self, joints: &[usize]) -> IkSolver {
        self.movable = vec![false; self.skeleton.len()];
        for &j in joints {
            self.movable[j] = true;
        }
        self
    }

    /// The skeleton solved on.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// The configuration.
    pub fn config(&self) -> &IkConfig {
        &self.config
    }

    /// Moves `rotations` (and the root's entry of `translations` if `move_root`) so that the
    /// targets' points come as close as they can to the targets, starting from the pose given.
    ///
    /// `translations` are the joints' local translations (offsets; the root's is its world
    /// position). Rotations change by small rotation vectors, so every bone keeps its length.
    ///
    /// # Panics
    /// When the slices do not have one entry per joint, or a target names no joint.
    #[track_caller]
    pub fn solve(
        &mut self,
        translations: &mut [Vector3<f64>],
        rotations: &mut [UnitQuaternion<f64>],
        targets: &[Target],
    ) -> IkReport {
        let n = self.skeleton.len();
        assert!(
            translations.len() == n && rotations.len() == n,
            "IK needs one translation and rotation per joint"
        );
        assert!(
            targets.iter().all(|t| t.joint < n),
            "a target names no joint"
        );
        let unknowns = self.assign_columns(targets);
        let (mut cost, mut max_error) = self.evaluate(translations, rotations, targets);
        let total_weight: f64 = targets.iter().map(|t| t.weight).sum();
        let report = |cost: f64, max_error: f64, iterations: usize, tolerance: f64| IkReport {
            residual: if total_weight > 0.0 {
                (cost / total_weight).sqrt()
            } else {
                0.0
            },
            max_error,
            iterations,
            converged: max_error <= tolerance,
        };
        let tolerance = self.config.tolerance;
        if max_error <= tolerance || unknowns == 0 {
            return report(cost, max_error, 0, tolerance);
        }
        let (mut lambda, lambda_min, lambda_max, adaptive) = match self.config.damping {
            Damping::Fixed(l) => (l, l, l, false),
            Damping::Adaptive { initial, min, max } => (initial, min, max, true),
        };
        let mut iterations = 0;
        while iterations < self.config.max_iterations {
            // The positions of the current pose are in self.positions / self.world.
            self.build_normal_equations(targets, unknowns);
            let mut root = translations[0];
            let accepted = loop {
                if !self.solve_step(unknowns, lambda) {
                    if !adaptive || lambda >= lambda_max {
                        break None;
                    }
                    lambda = (lambda * 4.0).min(lambda_max);
                    continue;
                }
                self.trial_rotations.copy_from_slice(rotations);
                root = translations[0];
                self.apply_step(&mut root);
                let saved_root = std::mem::replace(&mut translations[0], root);
                let (trial_cost, trial_max) = {
                    let trial = std::mem::take(&mut self.trial_rotations);
                    let result = self.evaluate(translations, &trial, targets);
                    self.trial_rotations = trial;
                    result
                };
                translations[0] = saved_root;
                if !adaptive || trial_cost <= cost {
                    break Some((trial_cost, trial_max));
                }
                if lambda >= lambda_max {
                    break None;
                }
                lambda = (lambda * 4.0).min(lambda_max);
            };
            let Some((new_cost, new_max)) = accepted else {
                // No step lowers the residual: restore the current pose's kinematics.
                self.evaluate(translations, rotations, targets);
                break;
            };
            rotations.copy_from_slice(&self.trial_rotations);
            if self.config.move_root {
                translations[0] = root;
            }
            // How much closer the points came, as a root-mean-square distance.
            let improvement = (cost / total_weight).sqrt() - (new_cost / total_weight).sqrt();
            cost = new_cost;
            max_error = new_max;
            iterations += 1;
            if adaptive {
                lambda = (lambda * 0.5).max(lambda_min);
            }
            if max_error <= tolerance {
                break;
            }
            // Stalled at the closest pose there is (targets out of reach, or inconsistent
            // with each other): a step that brings the points closer by less than a hundredth
            // of the tolerance cannot change the answer in any way that matters.
            if improvement < 0.01 * tolerance {
                break;
            }
        }
        report(cost, max_error, iterations, tolerance)
    }

    /// Gives each joint whose rotation moves some target point three columns, children before
    /// parents; the root's translation, if it moves, the last three. Also records each row's
    /// envelope (`first`): a joint couples only to the joints above and below it, so with this
    /// order the normal matrix left of a joint's first descendant is zero, and stays zero in its
    /// Cholesky factor. Returns the number of unknowns.
    fn assign_columns(&mut self, targets: &[Target]) -> usize {
        let n = self.skeleton.len();
        // A joint's rotation matters when a target point lies beyond it: on a descendant, or
        // on the joint itself at an offset.
        let mut matters = vec![false; n];
        for target in targets.iter().filter(|t| t.weight > 0.0) {
            if target.offset.norm() > 0.0 {
                matters[target.joint] = true;
            }
            for a in self.skeleton.ancestors(target.joint).skip(1) {
                matters[a] = true;
            }
        }
        // Depth-first order lists parents first, so its reverse lists children first.
        let mut next = 0;
        for j in (0..n).rev() {
            self.column[j] = if matters[j] && self.movable[j] {
                next += 3;
                Some(next - 3)
            } else {
                None
            };
        }
        let mut lowest = vec![usize::MAX; n];
        for j in (0..n).rev() {
            if let Some(c) = self.column[j] {
                lowest[j] = lowest[j].min(c);
            }
            if let Some(p) = self.skeleton.parents()[j] {
                lowest[p] = lowest[p].min(lowest[j]);
            }
        }
        self.first.clear();
        self.first.resize(next, 0);
        for j in 0..n {
            if let Some(c) = self.column[j] {
                self.first[c..c + 3].fill(lowest[j]);
            }
        }
        if self.config.move_root {
            // The root's translation moves every point: its rows are full.
            self.first.extend([0, 0, 0]);
            next += 3;
        }
        next
    }

    /// Forward kinematics into the buffers; returns the weighted squared error and the largest
    /// distance.
    fn evaluate(
        &mut self,
        translations: &[Vector3<f64>],
        rotations: &[UnitQuaternion<f64>],
        targets: &[Target],
    ) -> (f64, f64) {
        self.skeleton.forward_kinematics_into(
            translations,
            rotations,
            &mut self.positions,
            &mut self.world,
        );
        let mut cost = 0.0;
        let mut max_error: f64 = 0.0;
        for target in targets {
            let point = self.positions[target.joint] + self.world[target.joint] * target.offset;
            let distance = (target.position - point).component_mul(&target.axes).norm();
            cost += target.weight * distance * distance;
            max_error = max_error.max(distance);
        }
        (cost, max_error)
    }

    /// `J^T W J` into `normal` and `J^T W e` into `gradient`, one target at a time: a target
    /// only involves the joints above it, so its blocks are few.
    fn build_normal_equations(&mut self, targets: &[Target], unknowns: usize) {
        self.normal.clear();
        self.normal.resize(unknowns * unknowns, 0.0);
        self.gradient.clear();
        self.gradient.resize(unknowns, 0.0);
        let root_column = self.config.move_root.then(|| unknowns - 3);
        for target in targets.iter().filter(|t| t.weight > 0.0) {
            let point = self.positions[target.joint] + self.world[target.joint] * target.offset;
            let error = target.position - point;
            self.blocks.clear();
            for a in self.skeleton.ancestors(target.joint) {
                if let Some(column) = self.column[a] {
                    // d point / d (rotation vector in a's frame) = -[r]x W_a.
                    let r = point - self.positions[a];
                    let block = -r.cross_matrix() * self.world[a].to_rotation_matrix().into_inner();
                    self.blocks.push((column, block));
                }
            }
            if let Some(column) = root_column {
                self.blocks.push((column, Matrix3::identity()));
            }
            // W = weight x diag(axes): axes that do not count contribute nothing.
            let w = Matrix3::from_diagonal(&(target.axes * target.weight));
            // Blocks run from the target's joint up to the root, so their columns increase:
            // block i with an earlier block j fills the lower triangle at (i, j). Only the
            // lower triangle is kept (Cholesky reads nothing else).
            for (i, (ci, bi)) in self.blocks.iter().enumerate() {
                let weighted = bi.transpose() * w;
                let g = weighted * error;
                for k in 0..3 {
                    self.gradient[ci + k] += g[k];
                }
                for (cj, bj) in &self.blocks[..=i] {
                    let product = weighted * bj;
                    for r in 0..3 {
                        let row = (ci + r) * unknowns + cj;
                        let columns = if ci == cj { r + 1 } else { 3 };
                        for c in 0..columns {
                            self.normal[row + c] += product[(r, c)];
                        }
                    }
                }
            }
        }
    }

    /// Solves the damped normal equations into `step`; false if that failed.
    fn solve_step(&mut self, unknowns: usize, lambda: f64) -> bool {
        self.factor.clear();
        self.factor.extend_from_slice(&self.normal);
        for i in 0..unknowns {
            self.factor[i * unknowns + i] += lambda * lambda;
        }
        self.step.clear();
        self.step.extend_from_slice(&self.gradient);
        cholesky::solve_in_place(&mut self.factor, unknowns, &self.first, &mut self.step)
            && self.step.iter().all(|v| v.is_finite())
    }

    /// Applies `step` to `trial_rotations` (local rotation vectors) and `root`.
    fn apply_step(&mut self, root: &mut Vector3<f64>) {
        for j in 0..self.skeleton.len() {
            if let Some(c) = self.column[j] {
                let delta = Vector3::new(self.step[c], self.step[c + 1], self.step[c + 2]);
                let mut rotation =
                    self.trial_rotations[j] * UnitQuaternion::from_scaled_axis(delta);
                rotation.renormalize_fast();
                self.trial_rotations[j] = rotation;
            }
        }
        if self.config.move_root {
            let c = self.step.len() - 3;
            *root += Vector3::new(self.step[c], self.step[c + 1], self.step[c + 2]);
        }
    }
}
