//! Weighted Procrustes alignment: the scale between two bodies, as the paper computes it.
//!
//! Given points `p_j` (a source T-pose), `q_j` (the reference T-pose) and weights `w_j >= 0`:
//!
//! 1. [`rigid`]: the rotation `R` (proper, det +1) and translation `t` minimizing
//!    `sum w_j |(R p_j + t) - q_j|^2` (Sorkine 2009, weighted Kabsch);
//! 2. [`scale`]: the factor `alpha` minimizing `sum w_j |alpha R (p_j + t') - q_j|^2`, the
//!    paper's second step, where `t'` is free (see [`Scaled`] for its value). That is the
//!    ratio of the weighted spreads about the centroids along the aligned directions.
//!
//! [`paper_scale`] runs both; [`umeyama`] is the closed-form weighted similarity for comparison
//! (it yields the same rotation and scale). Tests hold all three to Horn's independent
//! quaternion solution on noisy and mirrored points. Points and weights
//! are plain nalgebra values; units are the caller's.
//!
//! ```
//! use mocap_procrustes::{nalgebra::{Rotation3, Vector3}, paper_scale};
//!
//! let p = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 2.0, 0.0),
//!          Vector3::new(0.0, 0.0, 3.0)];
//! let rotation = Rotation3::from_euler_angles(0.1, 0.2, 0.3);
//! let q: Vec<_> = p.iter().map(|x| 1.5 * (rotation * x) + Vector3::new(1.0, 2.0, 3.0)).collect();
//! let weights = [1.0, 2.0, 1.0, 0.5];
//!
//! let found = paper_scale(&p, &q, &weights)?;
//! assert!((found.alpha - 1.5).abs() < 1e-12);
//! assert!((found.rigid.rotation.matrix() - rotation.matrix()).norm() < 1e-12);
//! // Mapping p through the result lands on q.
//! assert!((found.apply(&p[2]) - q[2]).norm() < 1e-12);
//! # Ok::<(), mocap_procrustes::ProcrustesError>(())
//! ```
#![warn(missing_docs)]

use nalgebra::{Matrix3, Rotation3, Vector3};

/// nalgebra, whose types appear in this crate's signatures.
pub use nalgebra;

/// Inputs that have no Procrustes answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProcrustesError {
    /// `p`, `q` and the weights differ in length.
    #[error("{p} source points, {q} target points and {weights} weights: they must match")]
    CountMismatch {
        /// Source points.
        p: usize,
        /// Target points.
        q: usize,
        /// Weights.
        weights: usize,
    },
    /// A weight is negative, NaN or infinite, or a point is not finite.
    #[error("point or weight {index} is not a finite (non-negative) number")]
    BadValue {
        /// Index of the offending point.
        index: usize,
    },
    /// Fewer than three points carry weight.
    #[error("{0} points have positive weight; at least 3 are needed")]
    TooFewPoints(usize),
    /// All weighted points of one set coincide, so no rotation is defined.
    #[error("all weighted {0} points coincide; no rotation fits them")]
    Coincident(&'static str),
}

/// `x -> R x + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// A proper rotation (det +1).
    pub rotation: Rotation3<f64>,
    /// Applied after the rotation.
    pub translation: Vector3<f64>,
}

impl Rigid {
    /// `R x + t`.
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * x + self.translation
    }
}

/// The paper's result: the rigid step and the scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaled {
    /// Step 1: the best rigid transform, unscaled.
    pub rigid: Rigid,
    /// Step 2: the best scale `alpha`.
    pub alpha: f64,
    /// The `t'` of the paper's form `alpha R (p + t')` at the optimum:
    /// `t' = R^T q_mean / alpha - p_mean` (weighted means).
    pub translation_before_rotation: Vector3<f64>,
}

impl Scaled {
    /// `alpha R (x + t')`: the scaled alignment of a source point.
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.alpha * (self.rigid.rotation * (x + self.translation_before_rotation))
    }
}

/// `x -> s R x + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// Scale.
    pub scale: f64,
    /// A proper rotation.
    pub rotation: Rotation3<f64>,
    /// Applied last.
    pub translation: Vector3<f64>,
}

impl Similarity {
    /// `s R x + t`.
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.scale * (self.rotation * x) + self.translation
    }
}

/// Weighted centroids and the cross-covariance, after the input checks.
struct Moments {
    p_mean: Vector3<f64>,
    q_mean: Vector3<f64>,
    /// `sum w (p - p_mean)(q - q_mean)^T`.
    covariance: Matrix3<f64>,
    /// `sum w |p - p_mean|^2`.
    p_spread: f64,
}

fn moments(p: &[Vector3<f64>], q: &[Vector3<f64>], w: &[f64]) -> Result<Moments, ProcrustesError> {
    if p.len() != q.len() || p.len() != w.len() {
        return Err(ProcrustesError::CountMismatch {
            p: p.len(),
            q: q.len(),
            weights: w.len(),
        });
    }
    let mut total = 0.0;
    let mut positive = 0;
    let mut p_sum = Vector3::zeros();
    let mut q_sum = Vector3::zeros();
    for (index, ((pj, qj), &wj)) in p.iter().zip(q).zip(w).enumerate() {
        let finite =
            wj.is_finite() && wj >= 0.0 && pj.iter().chain(qj.iter()).all(|v| v.is_finite());
        if !finite {
            return Err(ProcrustesError::BadValue { index });
        }
        if wj > 0.0 {
            positive += 1;
        }
        total += wj;
        p_sum += wj * pj;
        q_sum += wj * qj;
    }
    if positive < 3 {
        return Err(ProcrustesError::TooFewPoints(positive));
    }
    let (p_mean, q_mean) = (p_sum / total, q_sum / total);
    let mut covariance = Matrix3::zeros();
    let mut p_spread = 0.0;
    let mut q_spread = 0.0;
    for ((pj, qj), &wj) in p.iter().zip(q).zip(w) {
        let (dp, dq) = (pj - p_mean, qj - q_mean);
        covariance += wj * dp * dq.transpose();
        p_spread += wj * dp.norm_squared();
        q_spread += wj * dq.norm_squared();
    }
    // Relative to the points' own size, so that the test does not depend on units.
    let size = p_mean.norm().max(q_mean.norm()).max(1.0);
    let tiny = 1e-24 * size * size * total;
    if p_spread <= tiny {
        return Err(ProcrustesError::Coincident("source"));
    }
    if q_spread <= tiny {
        return Err(ProcrustesError::Coincident("target"));
    }
    Ok(Moments {
        p_mean,
        q_mean,
        covariance,
        p_spread,
    })
}

/// The rotation maximizing `trace(R^T ... )`: `R = V diag(1, 1, d) U^T` for `H = U S V^T`, with
/// `d = sign(det(V U^T))` so that a reflection is never returned (Sorkine 2009, section 4).
///
/// When the points are collinear (one singular value dominates), every rotation about the
/// line fits equally well; the answer is then the shortest rotation taking the source line's
/// direction onto the target's, which is deterministic and turns nothing else.
fn best_rotation(m: &Moments) -> Rotation3<f64> {
    let svd = m.covariance.svd(true, true);
    let (u, v_t) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let s = svd.singular_values;
    let largest = s.max();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    if s[order[1]] <= 1e-12 * largest {
        let from = u.column(order[0]).into_owned();
        let to = v_t.row(order[0]).transpose();
        return Rotation3::rotation_between(&from, &to).unwrap_or_else(|| {
            // Opposite directions cannot happen (the singular value is positive); keep a
            // deterministic answer all the same.
            Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
        });
    }
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant();
    let mut correction = Matrix3::identity();
    // A reflection is undone along the direction that matters least: the smallest singular
    // value's (the order nalgebra returns them in is not relied on).
    if d < 0.0 {
        correction[(order[2], order[2])] = -1.0;
    }
    Rotation3::from_matrix_unchecked(v * correction * u.transpose())
}

/// Step 1: the weighted rigid transform minimizing `sum w_j |(R p_j + t) - q_j|^2`.
pub fn rigid(p: &[Vector3<f64>], q: &[Vector3<f64>], w: &[f64]) -> Result<Rigid, ProcrustesError> {
    let m = moments(p, q, w)?;
    let rotation = best_rotation(&m);
    Ok(Rigid {
        rotation,
        translation: m.q_mean - rotation * m.p_mean,
    })
}

/// Step 2 for a given rotation: `alpha` minimizing `sum w_j |alpha R (p_j + t') - q_j|^2` over
/// `alpha` and `t'`: `sum w <R (p - p_mean), q - q_mean> / sum w |p - p_mean|^2`.
pub fn scale(
    p: &[Vector3<f64>],
    q: &[Vector3<f64>],
    w: &[f64],
    rotation: &Rotation3<f64>,
) -> Result<f64, ProcrustesError> {
    let m = moments(p, q, w)?;
    Ok(scale_from(&m, rotation))
}

fn scale_from(m: &Moments, rotation: &Rotation3<f64>) -> f64 {
    // sum w <R dp, dq> = trace(R H) with H = sum w dp dq^T.
    (rotation.matrix() * m.covariance).trace() / m.p_spread
}

/// Both steps of the paper: the rigid transform, then the scale.
pub fn paper_scale(
    p: &[Vector3<f64>],
    q: &[Vector3<f64>],
    w: &[f64],
) -> Result<Scaled, ProcrustesError> {
    let m = moments(p, q, w)?;
    let rotation = best_rotation(&m);
    let alpha = scale_from(&m, &rotation);
    Ok(Scaled {
        rigid: Rigid {
            rotation,
            translation: m.q_mean - rotation * m.p_mean,
        },
        alpha,
        translation_before_rotation: rotation.inverse() * m.q_mean / alpha - m.p_mean,
    })
}

/// The weighted similarity minimizing `sum w_j |s R p_j + t - q_j|^2` (Umeyama 1991).
pub fn umeyama(
    p: &[Vector3<f64>],
    q: &[Vector3<f64>],
    w: &[f64],
) -> Result<Similarity, ProcrustesError> {
    let m = moments(p, q, w)?;
    let rotation = best_rotation(&m);
    let scale = scale_from(&m, &rotation);
    Ok(Similarity {
        scale,
        rotation,
        translation: m.q_mean - scale * (rotation * m.p_mean),
    })
}

/// `sum w_j |f(p_j) - q_j|^2`: what each transform minimizes.
pub fn weighted_residual(
    p: &[Vector3<f64>],
    q: &[Vector3<f64>],
    w: &[f64],
    transform: impl Fn(&Vector3<f64>) -> Vector3<f64>,
) -> f64 {
    p.iter()
        .zip(q)
        .zip(w)
        .map(|((pj, qj), wj)| wj * (transform(pj) - qj).norm_squared())
        .sum()
}
