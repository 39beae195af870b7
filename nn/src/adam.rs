//! Adam (Kingma and Ba 2015) with bias correction, in the arithmetic order of PyTorch's
//! `torch.optim.Adam` (single-tensor path), over both cores.

use crate::model::Parameters;
use crate::scalar::Scalar;
use crate::tape::Factors;
use ndarray::{ArrayD, ArrayViewMut2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Adam's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    /// Learning rate (1e-4 in the paper).
    pub learning_rate: f64,
    /// First-moment decay (0.9).
    pub beta1: f64,
    /// Second-moment decay (0.999).
    pub beta2: f64,
    /// Added to the root of the second moment (1e-8).
    pub epsilon: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            learning_rate: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }
}

/// Adam's state: the step count and both moments of every tensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam<T> {
    /// Settings; the learning rate may change between steps.
    pub config: AdamConfig,
    /// Steps taken.
    pub step: u64,
    /// First moments (PyTorch's `exp_avg`), one per parameter tensor.
    pub exp_avg: Vec<ArrayD<T>>,
    /// Second moments (`exp_avg_sq`).
    pub exp_avg_sq: Vec<ArrayD<T>>,
}

/// Values per task when a tensor is split across threads: large enough that scheduling costs
/// nothing, small enough that both cores share even the bias vectors' layers.
const CHUNK: usize = 1 << 15;

impl<T: Scalar> Adam<T> {
    /// Zero moments shaped like `params`.
    pub fn new(params: &Parameters<T>, config: AdamConfig) -> Adam<T> {
        let zeros = || {
            params
                .tensors()
                .iter()
                .map(|t| ArrayD::zeros(t.raw_dim()))
                .collect()
        };
        Adam {
            config,
            step: 0,
            exp_avg: zeros(),
            exp_avg_sq: zeros(),
        }
    }

    /// One update of every tensor by its gradient (same order as `params`).
    pub fn update(&mut self, params: &mut Parameters<T>, grads: &[ArrayD<T>]) {
        self.update_each(params, grads.iter().map(GradientRef::Values).collect());
    }

    /// [`Adam::update`] with some gradients left as a dense layer's [`Factors`]: each block of
    /// [`FACTORED_ROWS`] rows is multiplied out into a buffer that stays in cache and applied
    /// from there, so the whole gradient is never written to memory nor read back (measured
    /// in ARCHITECTURE.md).
    pub fn update_gradients(&mut self, params: &mut Parameters<T>, grads: &[Gradient<T>]) {
        let grads = grads
            .iter()
            .map(|g| match g {
                Gradient::Values(values) => GradientRef::Values(values),
                Gradient::Factors(factors) => GradientRef::Factors(factors),
            })
            .collect();
        self.update_each(params, grads);
    }

    fn update_each(&mut self, params: &mut Parameters<T>, grads: Vec<GradientRef<'_, T>>) {
        assert_eq!(
            grads.len(),
            params.tensors().len(),
            "one gradient per tensor"
        );
        self.step += 1;
        let step = StepConstants::new(&self.config, self.step);
        for (((p, g), m), v) in params
            .tensors_mut()
            .iter_mut()
            .zip(&grads)
            .zip(&mut self.exp_avg)
            .zip(&mut self.exp_avg_sq)
        {
            let p = p.as_slice_mut().expect("parameters are standard layout");
            let m = m.as_slice_mut().expect("standard layout");
            let v = v.as_slice_mut().expect("standard layout");
            match g {
                GradientRef::Values(g) => {
                    assert_eq!(p.len(), g.len(), "gradient shape differs from its tensor");
                    let g = g.as_standard_layout();
                    let g = g.as_slice().expect("standard layout");
                    p.par_chunks_mut(CHUNK)
                        .zip(g.par_chunks(CHUNK))
                        .zip(m.par_chunks_mut(CHUNK))
                        .zip(v.par_chunks_mut(CHUNK))
                        .for_each(|(((p, g), m), v)| step.apply(p, g, m, v));
                }
                GradientRef::Factors(factors) => {
                    let (rows, width) = factors.dim();
                    assert_eq!(
                        p.len(),
                        rows * width,
                        "gradient shape differs from its tensor"
                    );
                    let block = FACTORED_ROWS * width;
                    p.par_chunks_mut(block)
                        .zip(m.par_chunks_mut(block))
                        .zip(v.par_chunks_mut(block))
                        .enumerate()
                        .for_each_init(
                            || vec![T::zero(); block],
                            |buffer, (i, ((p, m), v))| {
                                let g = &mut buffer[..p.len()];
                                let view = ArrayViewMut2::from_shape((p.len() / width, width), g)
                                    .expect("a block of whole rows");
                                factors.rows_into(i * FACTORED_ROWS, view);
                                step.apply(p, g, m, v);
                            },
                        );
                }
            }
        }
    }
}

/// A tensor's gradient for [`Adam::update_gradients`].
#[derive(Debug, Clone)]
pub enum Gradient<T> {
    /// The gradient itself, shaped as its tensor.
    Values(ArrayD<T>),
    /// A dense weight's gradient as its two factors (`Tape::backward_factoring_dense`).
    Factors(Factors<T>),
}

enum GradientRef<'a, T> {
    Values(&'a ArrayD<T>),
    Factors(&'a Factors<T>),
}

/// Rows of a factored gradient formed at a time: 32 x 7,685 values of the paper's dense layer
/// are 983 kB, in the 2 MB L2 cache of the project's machine, and 32 is the row block of the
/// shallow products ([`crate::matmul`]).
const FACTORED_ROWS: usize = 32;

/// One step's constants, as PyTorch's single-tensor Adam computes them.
#[derive(Clone, Copy)]
struct StepConstants<T> {
    step_size: T,
    correction2_root: T,
    beta2: T,
    one_minus_beta1: T,
    one_minus_beta2: T,
    epsilon: T,
}

impl<T: Scalar> StepConstants<T> {
    fn new(c: &AdamConfig, step: u64) -> StepConstants<T> {
        let t = step as i32;
        let (beta1, beta2) = (T::from_f64(c.beta1), T::from_f64(c.beta2));
        StepConstants {
            step_size: T::from_f64(c.learning_rate / (1.0 - c.beta1.powi(t))),
            correction2_root: T::from_f64((1.0 - c.beta2.powi(t)).sqrt()),
            beta2,
            one_minus_beta1: T::one() - beta1,
            one_minus_beta2: T::one() - beta2,
            epsilon: T::from_f64(c.epsilon),
        }
    }

    fn apply(&self, p: &mut [T], g: &[T], m: &mut [T], v: &mut [T]) {
        let s = self;
        for i in 0..p.len() {
            // m.lerp_(g, 1 - beta1); v.mul_(beta2).addcmul_(g, g, 1 - beta2)
            m[i] = m[i] + s.one_minus_beta1 * (g[i] - m[i]);
            v[i] = v[i] * s.beta2 + s.one_minus_beta2 * g[i] * g[i];
            let denominator = v[i].sqrt() / s.correction2_root + s.epsilon;
            p[i] -= s.step_size * (m[i] / denominator);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{IxDyn, arr1};

    #[test]
    fn two_steps_match_values_computed_by_hand() {
        let mut params = Parameters::new(vec!["w".into()], vec![arr1(&[1.0f64, -2.0]).into_dyn()]);
        let config = AdamConfig {
            learning_rate: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        };
        let mut adam = Adam::new(&params, config);
        // Step 1, g = (0.5, -1): m = (0.05, -0.1), v = (2.5e-4, 1e-3); the corrected moments
        // are g and g², so the step is lr * g / (|g| + eps): 0.1 against the gradient's sign.
        adam.update(&mut params, &[arr1(&[0.5, -1.0]).into_dyn()]);
        let p = params.tensors()[0].clone();
        assert!((p[0] - (1.0 - 0.1 * 0.5 / (0.5 + 1e-8))).abs() < 1e-15);
        assert!((p[1] - (-2.0 + 0.1 * 1.0 / (1.0 + 1e-8))).abs() < 1e-15);
        // Step 2, g = (0.5, 3): m = 0.9 m + 0.1 g, v = 0.999 v + 0.001 g².
        adam.update(&mut params, &[arr1(&[0.5, 3.0]).into_dyn()]);
        let expected = |p0: f64, m1: f64, v1: f64, g: f64| {
            let m = 0.9 * m1 + 0.1 * g;
            let v = 0.999 * v1 + 0.001 * g * g;
            let m_hat = m / (1.0 - 0.81);
            let v_hat = v / (1.0 - 0.999f64.powi(2));
            p0 - 0.1 * m_hat / (v_hat.sqrt() + 1e-8)
        };
        let q = &params.tensors()[0];
        assert!(
            (q[0] - expected(p[0], 0.05, 2.5e-4, 0.5)).abs() < 1e-12,
            "{}",
            q[0]
        );
        assert!(
            (q[1] - expected(p[1], -0.1, 1e-3, 3.0)).abs() < 1e-12,
            "{}",
            q[1]
        );
        assert_eq!(adam.step, 2);
        assert_eq!(adam.exp_avg[0].shape(), [2]);
    }

    #[test]
    fn large_tensors_split_across_threads_update_every_value() {
        let n = 3 * CHUNK + 17;
        let mut params = Parameters::new(vec!["w".into()], vec![ArrayD::<f32>::zeros(IxDyn(&[n]))]);
        let mut adam = Adam::new(&params, AdamConfig::default());
        let grad = ArrayD::from_shape_fn(IxDyn(&[n]), |i| if i[0] % 2 == 0 { 1.0 } else { -1.0 });
        adam.update(&mut params, &[grad]);
        for (i, &p) in params.tensors()[0].iter().enumerate() {
            let expected = if i % 2 == 0 { -1e-4 } else { 1e-4 };
            assert!((p - expected).abs() < 1e-9, "value {i}: {p}");
        }
    }

    #[test]
    fn a_factored_gradient_updates_as_the_gradient_multiplied_out() {
        // A dense weight of 70 rows (two whole blocks and a part) from a tape's backward pass:
        // Adam on its factors must equal Adam on the gradient, step after step.
        use crate::Tape;
        let mut rng = crate::Rng::new(7);
        let mut random =
            |shape: &[usize]| ArrayD::from_shape_simple_fn(IxDyn(shape), || rng.normal());
        let (w0, b0, x) = (random(&[70, 37]), random(&[70]), random(&[3, 37]));
        let names = vec!["w".to_string(), "b".to_string()];
        let mut plain = Parameters::new(names.clone(), vec![w0.clone(), b0.clone()]);
        let mut fused = Parameters::new(names, vec![w0, b0]);
        let config = AdamConfig {
            learning_rate: 0.01,
            ..AdamConfig::default()
        };
        let (mut adam_plain, mut adam_fused) =
            (Adam::new(&plain, config), Adam::new(&fused, config));
        let pass = |params: &Parameters<f64>, factored: bool| {
            let mut tape = Tape::new();
            let w = tape.param(&params.tensors()[0]);
            let b = tape.param(&params.tensors()[1]);
            let xv = tape.input(x.clone(), false);
            let y = tape.linear(xv, w, b);
            let y = tape.elu(y);
            let loss = tape.mean(y);
            let mut grads = if factored {
                tape.backward_factoring_dense(loss)
            } else {
                tape.backward(loss)
            };
            let weight = match grads.take_factors(w) {
                Some(factors) => Gradient::Factors(factors),
                None => Gradient::Values(grads.take(w).unwrap()),
            };
            vec![weight, Gradient::Values(grads.take(b).unwrap())]
        };
        let values = |grads: Vec<Gradient<f64>>| -> Vec<ArrayD<f64>> {
            grads
                .into_iter()
                .map(|g| match g {
                    Gradient::Values(values) => values,
                    Gradient::Factors(_) => panic!("backward left a gradient factored"),
                })
                .collect()
        };
        for _ in 0..3 {
            let grads = values(pass(&plain, false));
            adam_plain.update(&mut plain, &grads);
            let grads = pass(&fused, true);
            assert!(
                matches!(grads[0], Gradient::Factors(_)),
                "the dense weight left factored"
            );
            adam_fused.update_gradients(&mut fused, &grads);
        }
        for (a, b) in plain.tensors().iter().zip(fused.tensors()) {
            for (p, q) in a.iter().zip(b) {
                assert!((p - q).abs() < 1e-12, "{p} against {q}");
            }
        }
        assert_eq!(adam_plain.exp_avg_sq, adam_fused.exp_avg_sq);
    }
}
