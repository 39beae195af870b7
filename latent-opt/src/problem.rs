//! The objective as a function of the decoder's input, for argmin.

use std::cell::{Cell, RefCell};

use argmin::core::{CostFunction, Error, Gradient};
use mocap_nn::{Model, Scalar, Tape};
use mocap_skeleton::{FEATURE_COUNT, FeatureFrame};
use ndarray::{ArrayD, IxDyn};

use crate::objective::{KinematicObjective, Terms};

/// A latent code with its terms and gradient.
type Evaluated = (Vec<f64>, Terms, Vec<f64>);

/// The decoder (weights frozen) followed by the kinematic objective: a function of one
/// window's latent code, flattened to `latent_frames * width` values.
#[derive(Debug)]
pub struct LatentProblem<'m, T: Scalar> {
    model: &'m Model<T>,
    objective: KinematicObjective,
    y_mean: Vec<f64>,
    y_std: Vec<f64>,
    /// The last point evaluated with its cost and gradient: argmin asks for the cost and the
    /// gradient of one point separately, and one decoder pass gives both.
    last: RefCell<Option<Evaluated>>,
    passes: Cell<u64>,
}

impl<'m, T: Scalar> LatentProblem<'m, T> {
    /// The problem for `model`'s decoder, whose outputs are de-standardized by the mean and
    /// deviation of each output channel.
    pub fn new(
        model: &'m Model<T>,
        objective: KinematicObjective,
        y_mean: &[f32],
        y_std: &[f32],
    ) -> Self {
        assert_eq!(y_mean.len(), FEATURE_COUNT, "one mean per feature");
        assert_eq!(y_std.len(), FEATURE_COUNT, "one deviation per feature");
        assert_eq!(
            model.config.channels, FEATURE_COUNT,
            "the model predicts the 69 features"
        );
        LatentProblem {
            model,
            objective,
            y_mean: y_mean.iter().map(|&v| f64::from(v)).collect(),
            y_std: y_std.iter().map(|&v| f64::from(v)).collect(),
            last: RefCell::new(None),
            passes: Cell::new(0),
        }
    }

    /// Decoder passes with gradient run so far.
    pub fn decoder_passes(&self) -> u64 {
        self.passes.get()
    }

    /// Replaces the trajectory the motion should follow (one (vx, vz, yaw velocity) per frame).
    pub fn set_reference_velocities(&mut self, velocities: Vec<[f64; 3]>) {
        self.objective.reference_velocities = velocities;
        *self.last.borrow_mut() = None;
    }

    /// The objective.
    pub fn objective(&self) -> &KinematicObjective {
        &self.objective
    }

    /// Values of one latent code.
    pub fn latent_len(&self) -> usize {
        let [frames, width] = self.model.config.latent_shape();
        frames * width
    }

    fn latent_array(&self, latent: &[f64]) -> ArrayD<T> {
        let [frames, width] = self.model.config.latent_shape();
        assert_eq!(
            latent.len(),
            frames * width,
            "latent code of the wrong size"
        );
        ArrayD::from_shape_vec(
            IxDyn(&[1, frames, width]),
            latent.iter().map(|&v| T::from_f64(v)).collect(),
        )
        .expect("size checked")
    }

    fn features_of(&self, output: ndarray::ArrayViewD<'_, T>) -> Vec<FeatureFrame> {
        output
            .as_slice()
            .expect("decoder output is row-major")
            .chunks_exact(FEATURE_COUNT)
            .map(|row| {
                std::array::from_fn(|c| Scalar::to_f64(row[c]) * self.y_std[c] + self.y_mean[c])
            })
            .collect()
    }

    /// The decoded motion's features (de-standardized).
    pub fn decode(&self, latent: &[f64]) -> Vec<FeatureFrame> {
        let mut tape = Tape::new();
        let vars = self.model.record(&mut tape, false);
        let input = tape.input(self.latent_array(latent), false);
        let output = self.model.decode(&mut tape, &vars, input);
        self.features_of(tape.value(output))
    }

    /// The objective's terms at `latent`, and its gradient with respect to `latent`.
    pub fn evaluate(&self, latent: &[f64]) -> (Terms, Vec<f64>) {
        if let Some((point, terms, gradient)) = self.last.borrow().as_ref()
            && point.as_slice() == latent
        {
            return (*terms, gradient.clone());
        }
        self.passes.set(self.passes.get() + 1);
        let mut tape = Tape::new();
        let vars = self.model.record(&mut tape, false);
        let input = tape.input(self.latent_array(latent), true);
        let output = self.model.decode(&mut tape, &vars, input);
        let features = self.features_of(tape.value(output));
        let (terms, feature_grad) = self.objective.evaluate_with_gradient(&features);
        // Through the de-standardization y = ŷ σ + μ.
        let seed: Vec<T> = feature_grad
            .iter()
            .flat_map(|row| {
                row.iter()
                    .enumerate()
                    .map(|(c, &g)| T::from_f64(g * self.y_std[c]))
            })
            .collect();
        let seed = ArrayD::from_shape_vec(tape.value(output).raw_dim(), seed).expect("same size");
        let grads = tape.backward_with(output, seed);
        let gradient: Vec<f64> = grads
            .get(input)
            .expect("the output depends on the latent code")
            .iter()
            .map(|&g| Scalar::to_f64(g))
            .collect();
        *self.last.borrow_mut() = Some((latent.to_vec(), terms, gradient.clone()));
        (terms, gradient)
    }
}

// On references, so that the caller keeps the problem (and its model borrow) after a run.
impl<T: Scalar> CostFunction for &LatentProblem<'_, T> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, latent: &Self::Param) -> Result<f64, Error> {
        let (terms, _) = self.evaluate(latent);
        if !terms.total.is_finite() {
            return Err(argmin::core::ArgminError::InvalidParameter {
                text: "the objective is not finite".into(),
            }
            .into());
        }
        Ok(terms.total)
    }
}

impl<T: Scalar> Gradient for &LatentProblem<'_, T> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;

    fn gradient(&self, latent: &Self::Param) -> Result<Vec<f64>, Error> {
        Ok(self.evaluate(latent).1)
    }
}
