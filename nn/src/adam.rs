//! Adam (Kingma and Ba 2015) with bias correction, in the arithmetic order of PyTorch's
//! `torch.optim.Adam` (single-tensor path), over both cores.

use crate::model::Parameters;
use crate::scalar::Scalar;
use ndarray::ArrayD;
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
        assert_eq!(
            grads.len(),
            params.tensors().len(),
            "one gradient per tensor"
        );
        self.step += 1;
        let c = self.config;
        let t = self.step as i32;
        let step_size = T::from_f64(c.learning_rate / (1.0 - c.beta1.powi(t)));
        let correction2_root = T::from_f64((1.0 - c.beta2.powi(t)).sqrt());
        let (beta1, beta2) = (T::from_f64(c.beta1), T::from_f64(c.beta2));
        let (one_minus_beta1, one_minus_beta2) = (T::one() - beta1, T::one() - beta2);
        let epsilon = T::from_f64(c.epsilon);
        for (((p, g), m), v) in params
            .tensors_mut()
            .iter_mut()
            .zip(grads)
            .zip(&mut self.exp_avg)
            .zip(&mut self.exp_avg_sq)
        {
            assert_eq!(
                p.shape(),
                g.shape(),
                "gradient shape differs from its tensor"
            );
            let g = g.as_standard_layout();
            let slices = (
                p.as_slice_mut().expect("parameters are standard layout"),
                g.as_slice().expect("standard layout"),
                m.as_slice_mut().expect("standard layout"),
                v.as_slice_mut().expect("standard layout"),
            );
            slices
                .0
                .par_chunks_mut(CHUNK)
                .zip(slices.1.par_chunks(CHUNK))
                .zip(slices.2.par_chunks_mut(CHUNK))
                .zip(slices.3.par_chunks_mut(CHUNK))
                .for_each(|(((p, g), m), v)| {
                    for i in 0..p.len() {
                        // m.lerp_(g, 1 - beta1); v.mul_(beta2).addcmul_(g, g, 1 - beta2)
                        m[i] = m[i] + one_minus_beta1 * (g[i] - m[i]);
                        v[i] = v[i] * beta2 + one_minus_beta2 * g[i] * g[i];
                        let denominator = v[i].sqrt() / correction2_root + epsilon;
                        p[i] -= step_size * (m[i] / denominator);
                    }
                });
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
}
