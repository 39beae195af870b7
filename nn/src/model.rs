//! The paper's network (Table 1): a convolutional autoencoder over time whose bottleneck is
//! joined with the five bone ratios by one dense layer.

use crate::rng::Rng;
use crate::scalar::Scalar;
use crate::tape::{Tape, Var};
use ndarray::{ArrayD, IxDyn};
use serde::{Deserialize, Serialize};

/// The sizes of the network. [`ModelConfig::paper`] is Table 1; smaller widths give the same
/// architecture for tests and quick runs.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Frames of a window (240); a multiple of 8, the three poolings.
    pub frames: usize,
    /// Values per frame (69).
    pub channels: usize,
    /// Bone ratios appended to the bottleneck (5).
    pub ratios: usize,
    /// Output channels of the three encoder convolutions (64, 128, 256); the decoder mirrors them.
    pub widths: [usize; 3],
    /// Convolution kernel length, odd (7).
    pub kernel: usize,
}

impl ModelConfig {
    /// Table 1 of the paper: about 60 M parameters, 59 M of them in the dense layer.
    pub fn paper() -> ModelConfig {
        ModelConfig {
            frames: 240,
            channels: 69,
            ratios: 5,
            widths: [64, 128, 256],
            kernel: 7,
        }
    }

    /// Frames of the bottleneck (30 for the paper's model).
    pub fn latent_frames(&self) -> usize {
        self.frames / 8
    }

    /// Shape of one window's latent code, the decoder's input: `(latent_frames, widths[2])`.
    pub fn latent_shape(&self) -> [usize; 2] {
        [self.latent_frames(), self.widths[2]]
    }

    /// Why these sizes cannot make a network, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        if self.frames == 0 || self.frames % 8 != 0 {
            return Err(format!(
                "frames must be a positive multiple of 8, not {}",
                self.frames
            ));
        }
        if self.kernel % 2 == 0 {
            return Err(format!("the kernel must be odd, not {}", self.kernel));
        }
        if self.channels == 0 || self.widths.contains(&0) {
            return Err("channels and widths must be positive".into());
        }
        Ok(())
    }

    /// The layers in order: name, input and output channels (convolutions) or sizes (dense).
    pub fn layers(&self) -> Vec<Layer> {
        let [w1, w2, w3] = self.widths;
        let latent = self.latent_frames() * w3;
        let conv = |name: &'static str, inputs, outputs| Layer {
            name,
            kind: LayerKind::Conv1d {
                kernel: self.kernel,
            },
            inputs,
            outputs,
        };
        vec![
            conv("encoder.conv1", self.channels, w1),
            conv("encoder.conv2", w1, w2),
            conv("encoder.conv3", w2, w3),
            Layer {
                name: "latent.dense",
                kind: LayerKind::Dense,
                inputs: latent + self.ratios,
                outputs: latent,
            },
            conv("decoder.conv1", w3, w3),
            conv("decoder.conv2", w3, w2),
            conv("decoder.conv3", w2, w1),
            conv("decoder.conv4", w1, self.channels),
        ]
    }
}

/// What a layer is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayerKind {
    /// Convolution over time, weight `(out, in, kernel)` as PyTorch's `Conv1d`.
    Conv1d {
        /// Kernel length.
        kernel: usize,
    },
    /// Weight `(out, in)` as PyTorch's `Linear`.
    Dense,
}

/// One layer with parameters: `<name>.weight` and `<name>.bias`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layer {
    /// PyTorch-style module path, as the tensors are named in checkpoints.
    pub name: &'static str,
    /// Convolution or dense.
    pub kind: LayerKind,
    /// Input channels or features.
    pub inputs: usize,
    /// Output channels or features.
    pub outputs: usize,
}

impl Layer {
    fn weight_shape(&self) -> Vec<usize> {
        match self.kind {
            LayerKind::Conv1d { kernel } => vec![self.outputs, self.inputs, kernel],
            LayerKind::Dense => vec![self.outputs, self.inputs],
        }
    }

    fn fan_in(&self) -> usize {
        match self.kind {
            LayerKind::Conv1d { kernel } => self.inputs * kernel,
            LayerKind::Dense => self.inputs,
        }
    }

    fn fan_out(&self) -> usize {
        match self.kind {
            LayerKind::Conv1d { kernel } => self.outputs * kernel,
            LayerKind::Dense => self.outputs,
        }
    }
}

/// Named tensors, in a fixed order (weight then bias, layer by layer).
#[derive(Debug, Clone, PartialEq)]
pub struct Parameters<T> {
    names: Vec<String>,
    tensors: Vec<ArrayD<T>>,
}

impl<T: Scalar> Parameters<T> {
    /// Parameters from names and tensors of equal count.
    pub fn new(names: Vec<String>, tensors: Vec<ArrayD<T>>) -> Parameters<T> {
        assert_eq!(names.len(), tensors.len(), "one name per tensor");
        let tensors = tensors
            .into_iter()
            .map(|t| t.as_standard_layout().into_owned())
            .collect();
        Parameters { names, tensors }
    }

    /// Tensor names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Tensors, in order.
    pub fn tensors(&self) -> &[ArrayD<T>] {
        &self.tensors
    }

    /// Tensors to update in place (an optimizer). Shapes must not change.
    pub fn tensors_mut(&mut self) -> &mut [ArrayD<T>] {
        &mut self.tensors
    }

    /// The tensor of this name.
    pub fn get(&self, name: &str) -> Option<&ArrayD<T>> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| &self.tensors[i])
    }

    /// Every tensor on `tape`, in order: trainable (gradients computed) or frozen.
    pub fn record<'p>(&'p self, tape: &mut Tape<'p, T>, trainable: bool) -> Vec<Var> {
        self.tensors
            .iter()
            .map(|t| {
                if trainable {
                    tape.param(t)
                } else {
                    tape.constant(t)
                }
            })
            .collect()
    }

    /// Number of values in all tensors.
    pub fn count(&self) -> usize {
        self.tensors.iter().map(ArrayD::len).sum()
    }

    /// The same values in another element type.
    pub fn cast<U: Scalar>(&self) -> Parameters<U> {
        Parameters {
            names: self.names.clone(),
            tensors: self
                .tensors
                .iter()
                .map(|t| t.mapv(|v| U::from_f64(v.to_f64())))
                .collect(),
        }
    }
}

/// The parameters of one model recorded on a tape, by layer.
#[derive(Debug, Clone)]
pub struct ModelVars {
    /// One [`Var`] per tensor of [`Parameters`], same order.
    pub params: Vec<Var>,
}

impl ModelVars {
    fn layer(&self, index: usize) -> (Var, Var) {
        (self.params[2 * index], self.params[2 * index + 1])
    }
}

/// The network: its sizes and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Model<T> {
    /// The sizes.
    pub config: ModelConfig,
    /// Weights and biases, named as a PyTorch module of the same layers names them.
    pub params: Parameters<T>,
}

impl<T: Scalar> Model<T> {
    /// A freshly initialized network: He-normal weights for the convolutions followed by
    /// ReLU, Glorot-uniform for the dense layer (ELU) and the last convolution (linear),
    /// zero biases, all drawn from `seed`.
    pub fn new(config: ModelConfig, seed: u64) -> Model<T> {
        config
            .check()
            .unwrap_or_else(|why| panic!("ModelConfig: {why}"));
        let mut rng = Rng::new(seed);
        let layers = config.layers();
        let last = layers.len() - 1;
        let mut names = Vec::new();
        let mut tensors = Vec::new();
        for (index, layer) in layers.iter().enumerate() {
            let shape = layer.weight_shape();
            let glorot = index == last || layer.kind == LayerKind::Dense;
            let weight = if glorot {
                let limit = (6.0 / (layer.fan_in() + layer.fan_out()) as f64).sqrt();
                ArrayD::from_shape_simple_fn(IxDyn(&shape), || {
                    T::from_f64(rng.uniform_in(-limit, limit))
                })
            } else {
                let deviation = (2.0 / layer.fan_in() as f64).sqrt();
                ArrayD::from_shape_simple_fn(IxDyn(&shape), || {
                    T::from_f64(deviation * rng.normal())
                })
            };
            names.push(format!("{}.weight", layer.name));
            tensors.push(weight);
            names.push(format!("{}.bias", layer.name));
            tensors.push(ArrayD::zeros(IxDyn(&[layer.outputs])));
        }
        Model {
            config,
            params: Parameters::new(names, tensors),
        }
    }

    /// Checks that `params` has this config's names and shapes, and makes the model.
    pub fn from_params(config: ModelConfig, params: Parameters<T>) -> Result<Model<T>, String> {
        config.check()?;
        let mut expected = Vec::new();
        for layer in config.layers() {
            expected.push((format!("{}.weight", layer.name), layer.weight_shape()));
            expected.push((format!("{}.bias", layer.name), vec![layer.outputs]));
        }
        if expected.len() != params.names.len() {
            return Err(format!(
                "{} tensors where the model has {}",
                params.names.len(),
                expected.len()
            ));
        }
        for ((name, shape), (have, tensor)) in expected
            .iter()
            .zip(params.names.iter().zip(&params.tensors))
        {
            if name != have || tensor.shape() != shape.as_slice() {
                return Err(format!(
                    "expected {name} {shape:?}, found {have} {:?}",
                    tensor.shape()
                ));
            }
        }
        Ok(Model { config, params })
    }

    /// Records every parameter on the tape: trainable (gradients computed) or frozen.
    pub fn record<'p>(&'p self, tape: &mut Tape<'p, T>, trainable: bool) -> ModelVars {
        ModelVars {
            params: self.params.record(tape, trainable),
        }
    }

    /// The encoder and the dense layer: `x (batch, frames, channels)`, `z (batch, ratios)` ->
    /// the latent code `(batch, latent_frames, widths[2])`.
    pub fn encode(&self, tape: &mut Tape<'_, T>, vars: &ModelVars, x: Var, z: Var) -> Var {
        let mut h = x;
        for layer in 0..3 {
            let (w, b) = vars.layer(layer);
            // The first layer's input is the caller's, which release keeps.
            h = then_release(tape, h, |tape, h| tape.conv1d(h, w, b));
            h = then_release(tape, h, |tape, h| tape.relu(h));
            h = then_release(tape, h, |tape, h| tape.max_pool2(h));
        }
        let batch = tape.value(x).shape()[0];
        let [frames, width] = self.config.latent_shape();
        let flat = then_release(tape, h, |tape, h| tape.reshape(h, &[batch, frames * width]));
        let joined = then_release(tape, flat, |tape, flat| tape.concat(flat, z));
        let (w, b) = vars.layer(3);
        let dense = then_release(tape, joined, |tape, joined| tape.linear(joined, w, b));
        let dense = then_release(tape, dense, |tape, dense| tape.elu(dense));
        then_release(tape, dense, |tape, dense| {
            tape.reshape(dense, &[batch, frames, width])
        })
    }

    /// The decoder: a latent code `(batch, latent_frames, widths[2])` -> `(batch, frames, channels)`.
    /// Table 1's layers are convolution, ReLU and upsampling, three times, then a last
    /// convolution; each upsampling and the convolution after it run as one op
    /// ([`Tape::upsample2_conv1d`]), which does 5/7 of the work.
    pub fn decode(&self, tape: &mut Tape<'_, T>, vars: &ModelVars, latent: Var) -> Var {
        let (w, b) = vars.layer(4);
        let mut h = tape.conv1d(latent, w, b);
        for layer in 5..8 {
            h = then_release(tape, h, |tape, h| tape.relu(h));
            let (w, b) = vars.layer(layer);
            h = then_release(tape, h, |tape, h| tape.upsample2_conv1d(h, w, b));
        }
        h
    }

    /// The whole network: (latent code, output).
    pub fn forward(&self, tape: &mut Tape<'_, T>, vars: &ModelVars, x: Var, z: Var) -> (Var, Var) {
        let latent = self.encode(tape, vars, x, z);
        (latent, self.decode(tape, vars, latent))
    }
}

/// `op` on `h`, then `h` released ([`Tape::release`]): within a layer stack each value is
/// read by the next op alone, so without gradients it need not outlive it.
fn then_release<'p, T: Scalar>(
    tape: &mut Tape<'p, T>,
    h: Var,
    op: impl FnOnce(&mut Tape<'p, T>, Var) -> Var,
) -> Var {
    let out = op(tape, h);
    tape.release(h);
    out
}

/// The training loss on standardized values: `reconstruction * mean (ŷ - y)² + smoothness *
/// mean_t (ŷ_t - ŷ_{t-1})²` (1.0 and 0.2 in the paper). Returns (total, reconstruction term,
/// smoothness term) as scalars on the tape.
pub fn training_loss<T: Scalar>(
    tape: &mut Tape<'_, T>,
    output: Var,
    target: Var,
    weights: LossWeights,
) -> (Var, Var, Var) {
    let shape = tape.value(output).shape().to_vec();
    training_loss_over_frames(tape, output, target, &vec![shape[1]; shape[0]], weights)
}

/// [`training_loss`] over each window's first `real[w]` frames: the frames after (a short
/// clip's last pose, held to fill the window) are in neither term.
pub fn training_loss_over_frames<T: Scalar>(
    tape: &mut Tape<'_, T>,
    output: Var,
    target: Var,
    real: &[usize],
    weights: LossWeights,
) -> (Var, Var, Var) {
    let reconstruction = tape.mse_over_frames(output, target, real);
    let smooth = tape.smoothness_over_frames(output, real);
    let a = tape.scale(reconstruction, T::from_f64(weights.reconstruction));
    let b = tape.scale(smooth, T::from_f64(weights.smoothness));
    (tape.add(a, b), reconstruction, smooth)
}

/// Weights of the two training-loss terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossWeights {
    /// Weight of the mean squared error (1.0).
    pub reconstruction: f64,
    /// Weight of the temporal smoothness term (0.2).
    pub smoothness: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            reconstruction: 1.0,
            smoothness: 0.2,
        }
    }
}
