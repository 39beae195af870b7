//! Every op, every layer and a whole small model: the tape's gradients equal central
//! differences in f64, on random shapes and values.

use mocap_nn::{LossWeights, Model, ModelConfig, Rng, Tape, Var, training_loss};
use ndarray::{ArrayD, IxDyn};

/// Relative error allowed between the tape's gradient and central differences.
const TOLERANCE: f64 = 1e-6;
const STEP: f64 = 1e-6;

fn random(rng: &mut Rng, shape: &[usize]) -> ArrayD<f64> {
    ArrayD::from_shape_simple_fn(IxDyn(shape), || rng.normal())
}

/// Checks d/d(inputs) of `sum(weights * f(inputs))`, for random weights, against central
/// differences of every input value.
fn check<'m>(
    name: &str,
    seed: u64,
    inputs: Vec<ArrayD<f64>>,
    f: impl Fn(&mut Tape<'m, f64>, &[Var]) -> Var,
) {
    let mut rng = Rng::new(seed ^ 0xABCD);
    let evaluate = |inputs: &[ArrayD<f64>], weights: Option<&ArrayD<f64>>| {
        let mut tape = Tape::new();
        let vars: Vec<Var> = inputs.iter().map(|x| tape.input(x.clone(), true)).collect();
        let out = f(&mut tape, &vars);
        let value = tape.value(out).to_owned();
        let total = weights.map_or(0.0, |w| (&value * w).sum());
        (value, total)
    };
    let (value, _) = evaluate(&inputs, None);
    let weights = random(&mut rng, value.shape());
    let mut tape = Tape::new();
    let vars: Vec<Var> = inputs.iter().map(|x| tape.input(x.clone(), true)).collect();
    let out = f(&mut tape, &vars);
    let grads = tape.backward_with(out, weights.clone());
    for (index, input) in inputs.iter().enumerate() {
        let analytic = grads
            .get(vars[index])
            .unwrap_or_else(|| panic!("{name}: no gradient for input {index}"));
        assert_eq!(
            analytic.shape(),
            input.shape(),
            "{name}: gradient shape of input {index}"
        );
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 1e-8;
        for flat in 0..input.len() {
            let mut shifted = inputs.clone();
            shifted[index].as_slice_mut().expect("standard")[flat] += STEP;
            let (_, plus) = evaluate(&shifted, Some(&weights));
            shifted[index].as_slice_mut().expect("standard")[flat] -= 2.0 * STEP;
            let (_, minus) = evaluate(&shifted, Some(&weights));
            let numeric = (plus - minus) / (2.0 * STEP);
            let exact = analytic.as_slice().expect("standard")[flat];
            worst = worst.max((numeric - exact).abs());
            scale = scale.max(numeric.abs()).max(exact.abs());
        }
        let relative = worst / scale;
        assert!(
            relative < TOLERANCE,
            "{name}, input {index}: relative error {relative:.2e}"
        );
    }
}

#[test]
fn every_op_matches_central_differences() {
    for seed in 0..4u64 {
        let mut rng = Rng::new(seed);
        let (b, t, c, o) = (
            1 + rng.below(3),
            2 * (2 + rng.below(4)),
            1 + rng.below(4),
            1 + rng.below(5),
        );
        let kernel = [1, 3, 5, 7][rng.below(4)];
        let x3 = random(&mut rng, &[b, t, c]);
        let m = random(&mut rng, &[b, c]);
        check(
            "matmul",
            seed,
            vec![m.clone(), random(&mut rng, &[c, o])],
            |tape, v| tape.matmul(v[0], v[1]),
        );
        check(
            "linear",
            seed,
            vec![m.clone(), random(&mut rng, &[o, c]), random(&mut rng, &[o])],
            |tape, v| tape.linear(v[0], v[1], v[2]),
        );
        check(
            "add_bias",
            seed,
            vec![x3.clone(), random(&mut rng, &[c])],
            |tape, v| tape.add_bias(v[0], v[1]),
        );
        check(
            "conv1d",
            seed,
            vec![
                x3.clone(),
                random(&mut rng, &[o, c, kernel]),
                random(&mut rng, &[o]),
            ],
            |tape, v| tape.conv1d(v[0], v[1], v[2]),
        );
        check(
            "upsample2_conv1d",
            seed,
            vec![
                x3.clone(),
                random(&mut rng, &[o, c, kernel]),
                random(&mut rng, &[o]),
            ],
            |tape, v| tape.upsample2_conv1d(v[0], v[1], v[2]),
        );
        check("max_pool2", seed, vec![x3.clone()], |tape, v| {
            tape.max_pool2(v[0])
        });
        check("upsample2", seed, vec![x3.clone()], |tape, v| {
            tape.upsample2(v[0])
        });
        let start = rng.below(t);
        let count = 1 + rng.below(t - start);
        check("frames", seed, vec![x3.clone()], |tape, v| {
            tape.frames(v[0], start, count)
        });
        check("relu", seed, vec![x3.clone()], |tape, v| tape.relu(v[0]));
        check("elu", seed, vec![x3.clone()], |tape, v| tape.elu(v[0]));
        check("reshape", seed, vec![x3.clone()], |tape, v| {
            tape.reshape(v[0], &[b, t * c])
        });
        check(
            "concat",
            seed,
            vec![m.clone(), random(&mut rng, &[b, o])],
            |tape, v| tape.concat(v[0], v[1]),
        );
        check(
            "add",
            seed,
            vec![x3.clone(), random(&mut rng, &[b, t, c])],
            |tape, v| tape.add(v[0], v[1]),
        );
        check("scale", seed, vec![x3.clone()], |tape, v| {
            tape.scale(v[0], -1.7)
        });
        check("sum", seed, vec![x3.clone()], |tape, v| tape.sum(v[0]));
        check("mean", seed, vec![x3.clone()], |tape, v| tape.mean(v[0]));
        check(
            "mse",
            seed,
            vec![x3.clone(), random(&mut rng, &[b, t, c])],
            |tape, v| tape.mse(v[0], v[1]),
        );
        check("smoothness", seed, vec![x3.clone()], |tape, v| {
            tape.smoothness(v[0])
        });
        // Windows of every real length, one of them whole.
        let real: Vec<usize> = (0..b)
            .map(|w| if w == 0 { t } else { 2 + rng.below(t - 1) })
            .collect();
        check(
            "mse_over_frames",
            seed,
            vec![x3.clone(), random(&mut rng, &[b, t, c])],
            |tape, v| tape.mse_over_frames(v[0], v[1], &real),
        );
        check(
            "smoothness_over_frames",
            seed,
            vec![x3.clone()],
            |tape, v| tape.smoothness_over_frames(v[0], &real),
        );
        // A value used twice accumulates both gradients.
        check("shared input", seed, vec![x3.clone()], |tape, v| {
            let r = tape.relu(v[0]);
            tape.add(r, v[0])
        });
    }
}

#[test]
fn every_layer_matches_central_differences() {
    for seed in 0..3u64 {
        let mut rng = Rng::new(100 + seed);
        let (b, t, c, o) = (2, 8, 3, 4);
        // Encoder layer: conv, ReLU, pool.
        check(
            "encoder layer",
            seed,
            vec![
                random(&mut rng, &[b, t, c]),
                random(&mut rng, &[o, c, 3]),
                random(&mut rng, &[o]),
            ],
            |tape, v| {
                let h = tape.conv1d(v[0], v[1], v[2]);
                let h = tape.relu(h);
                tape.max_pool2(h)
            },
        );
        // Bottleneck: flatten, concat ratios, dense, ELU, reshape.
        check(
            "dense layer",
            seed,
            vec![
                random(&mut rng, &[b, 2, c]),
                random(&mut rng, &[b, 2]),
                random(&mut rng, &[2 * c, 2 * c + 2]),
                random(&mut rng, &[2 * c]),
            ],
            |tape, v| {
                let flat = tape.reshape(v[0], &[b, 2 * c]);
                let joined = tape.concat(flat, v[1]);
                let d = tape.linear(joined, v[2], v[3]);
                let d = tape.elu(d);
                tape.reshape(d, &[b, 2, c])
            },
        );
        // Decoder layer: conv, ReLU, upsample.
        check(
            "decoder layer",
            seed,
            vec![
                random(&mut rng, &[b, t, c]),
                random(&mut rng, &[o, c, 5]),
                random(&mut rng, &[o]),
            ],
            |tape, v| {
                let h = tape.conv1d(v[0], v[1], v[2]);
                let h = tape.relu(h);
                tape.upsample2(h)
            },
        );
    }
}

/// The decoder's fused op is the convolution of the upsampled input, value and gradients, for
/// every odd kernel and for clips as short as one frame (where taps fall past both ends).
#[test]
fn upsample2_conv1d_is_the_convolution_of_the_upsampled_input() {
    for seed in 0..12u64 {
        let mut rng = Rng::new(100 + seed);
        let (b, t, c, o) = (
            1 + rng.below(3),
            1 + rng.below(9),
            1 + rng.below(4),
            1 + rng.below(5),
        );
        let kernel = [1, 3, 5, 7, 9][rng.below(5)];
        let x = random(&mut rng, &[b, t, c]);
        let w = random(&mut rng, &[o, c, kernel]);
        let bias = random(&mut rng, &[o]);
        let seed_grad = random(&mut rng, &[b, 2 * t, o]);
        let run = |fused: bool| {
            let mut tape = Tape::<f64>::new();
            let (xv, wv, bv) = (
                tape.input(x.clone(), true),
                tape.input(w.clone(), true),
                tape.input(bias.clone(), true),
            );
            let y = if fused {
                tape.upsample2_conv1d(xv, wv, bv)
            } else {
                let up = tape.upsample2(xv);
                tape.conv1d(up, wv, bv)
            };
            let value = tape.value(y).to_owned();
            let grads = tape.backward_with(y, seed_grad.clone());
            let grad = |v| grads.get(v).unwrap().clone();
            (value, grad(xv), grad(wv), grad(bv))
        };
        let (fused, plain) = (run(true), run(false));
        for (name, a, b) in [
            ("value", &fused.0, &plain.0),
            ("x gradient", &fused.1, &plain.1),
            ("w gradient", &fused.2, &plain.2),
            ("b gradient", &fused.3, &plain.3),
        ] {
            assert_eq!(a.shape(), b.shape(), "{name}");
            for (p, q) in a.iter().zip(b) {
                assert!(
                    (p - q).abs() < 1e-12 * (1.0 + q.abs()),
                    "seed {seed}, kernel {kernel}, {t} frames: {name} {p} against {q}"
                );
            }
        }
    }
}

fn tiny() -> ModelConfig {
    ModelConfig {
        frames: 16,
        channels: 5,
        ratios: 3,
        widths: [3, 4, 5],
        kernel: 3,
    }
}

#[test]
fn the_whole_model_and_its_loss_match_central_differences() {
    for seed in 0..2u64 {
        let mut rng = Rng::new(200 + seed);
        let model = Model::<f64>::new(tiny(), seed);
        let x = random(&mut rng, &[2, 16, 5]);
        let y = random(&mut rng, &[2, 16, 5]);
        let z = random(&mut rng, &[2, 3]);
        let mut inputs = model.params.tensors().to_vec();
        inputs.extend([x, y, z]);
        let names = model.params.names().len();
        check("model loss", seed, inputs, |tape, v| {
            let vars = mocap_nn::ModelVars {
                params: v[..names].to_vec(),
            };
            let (_, out) = model.forward(tape, &vars, v[names], v[names + 2]);
            let (loss, _, _) = training_loss(tape, out, v[names + 1], LossWeights::default());
            loss
        });
    }
}

#[test]
fn the_decoder_gradient_reaches_the_latent_code_with_frozen_weights() {
    let mut rng = Rng::new(9);
    let model = Model::<f64>::new(tiny(), 4);
    let latent = random(&mut rng, &[1, 2, 5]);
    check("decoder from latent", 9, vec![latent], |tape, v| {
        let vars = model.record(tape, false);
        model.decode(tape, &vars, v[0])
    });
}

/// A forward pass with frozen weights and no gradient releases each layer's values as the
/// next layer takes them (`Tape::release`), and that changes no value: the same output to the
/// bit as a pass that keeps everything, on a fraction of the memory. Where a gradient is
/// wanted (the latent code, frozen weights), the values its reverse pass reads stay.
#[test]
fn released_values_change_no_output_and_no_gradient() {
    let mut rng = Rng::new(11);
    let model = Model::<f64>::new(tiny(), 6);
    let x = random(&mut rng, &[2, 16, 5]);
    let z = random(&mut rng, &[2, 3]);
    let pass = |trainable: bool| {
        let mut tape = Tape::new();
        let vars = model.record(&mut tape, trainable);
        let (xv, zv) = (tape.input(x.clone(), false), tape.input(z.clone(), false));
        let (latent, out) = model.forward(&mut tape, &vars, xv, zv);
        let latent = tape.value(latent).to_owned();
        (latent, tape.value(out).to_owned(), tape.held_scalars())
    };
    let (latent_kept, out_kept, held_kept) = pass(true);
    let (latent_freed, out_freed, held_freed) = pass(false);
    let bits = |a: &ArrayD<f64>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&out_kept), bits(&out_freed));
    assert_eq!(bits(&latent_kept), bits(&latent_freed));
    // Kept: the inputs and every layer's values. Released: the inputs, the latent code (the
    // caller reads it) and the output.
    let ends = x.len() + z.len() + latent_freed.len() + out_freed.len();
    assert_eq!(held_freed, ends, "kept {held_kept}");
    assert!(
        held_kept > 2 * held_freed,
        "{held_kept} against {held_freed}"
    );

    // The frozen decoder's gradient to its latent code, as the latent optimizer takes it,
    // equals the one from a tape whose weights are trainable (nothing released).
    let gradient = |trainable: bool| {
        let mut tape = Tape::new();
        let vars = model.record(&mut tape, trainable);
        let code = tape.input(latent_kept.clone(), true);
        let out = model.decode(&mut tape, &vars, code);
        let sum = tape.sum(out);
        tape.backward(sum).get(code).expect("a gradient").to_owned()
    };
    assert_eq!(bits(&gradient(true)), bits(&gradient(false)));
}

#[test]
#[should_panic(expected = "was released")]
fn a_released_value_cannot_be_read() {
    let mut tape = Tape::<f64>::new();
    let x = tape.input(ArrayD::from_elem(IxDyn(&[3]), -1.0), false);
    let y = tape.relu(x);
    let _ = tape.scale(y, 2.0);
    tape.release(y);
    let _ = tape.value(y);
}

#[test]
fn release_keeps_what_the_reverse_pass_reads() {
    let mut tape = Tape::<f64>::new();
    let x = tape.input(
        ArrayD::from_shape_vec(IxDyn(&[3]), vec![-1.0, 2.0, 3.0]).unwrap(),
        true,
    );
    let y = tape.relu(x);
    let total = tape.sum(y);
    tape.release(y);
    tape.release(x);
    assert_eq!(
        tape.value(y).iter().copied().collect::<Vec<_>>(),
        [0.0, 2.0, 3.0]
    );
    let grads = tape.backward(total);
    assert_eq!(
        grads.get(x).unwrap().iter().copied().collect::<Vec<_>>(),
        [0.0, 1.0, 1.0]
    );
}

/// The loss over each window's real frames is the loss of those frames alone: what follows
/// them (a padded clip's held pose) changes neither its value nor its gradient; and with every
/// window whole it is the plain loss to the bit.
#[test]
fn the_loss_over_real_frames_ignores_the_frames_after() {
    for seed in 0..5u64 {
        let mut rng = Rng::new(300 + seed);
        let (frames, channels) = (4 + rng.below(8), 1 + rng.below(4));
        let real = 2 + rng.below(frames - 1);
        let output = random(&mut rng, &[1, frames, channels]);
        let target = random(&mut rng, &[1, frames, channels]);
        let over_frames = |output: &ArrayD<f64>| {
            let mut tape = Tape::new();
            let (o, y) = (
                tape.input(output.clone(), true),
                tape.input(target.clone(), false),
            );
            let (loss, _, _) = mocap_nn::training_loss_over_frames(
                &mut tape,
                o,
                y,
                &[real],
                LossWeights::default(),
            );
            let value = tape.value(loss).first().copied().unwrap();
            let gradient = tape.backward(loss).get(o).unwrap().clone();
            (value, gradient)
        };
        let (value, gradient) = over_frames(&output);
        // The same frames cut out, as a window of `real` frames.
        let cut = |a: &ArrayD<f64>| {
            a.slice_axis(ndarray::Axis(1), ndarray::Slice::from(0..real))
                .to_owned()
        };
        let mut tape = Tape::new();
        let (o, y) = (
            tape.input(cut(&output), true),
            tape.input(cut(&target), false),
        );
        let (loss, _, _) = training_loss(&mut tape, o, y, LossWeights::default());
        let expected = tape.value(loss).first().copied().unwrap();
        assert!(
            (value - expected).abs() <= 1e-12 * expected.abs(),
            "{value} {expected}"
        );
        let expected_gradient = tape.backward(loss).get(o).unwrap().clone();
        let tail = gradient.slice_axis(ndarray::Axis(1), ndarray::Slice::from(real..));
        assert!(
            tail.iter().all(|&g| g == 0.0),
            "the held frames get a gradient"
        );
        let head = cut(&gradient);
        let worst = (&head - &expected_gradient)
            .mapv(f64::abs)
            .fold(0.0, |m: f64, &d| m.max(d));
        assert!(worst <= 1e-12, "gradients differ by {worst}");
        // Other values after the real frames: nothing changes.
        let mut changed = output.clone();
        changed
            .slice_axis_mut(ndarray::Axis(1), ndarray::Slice::from(real..))
            .mapv_inplace(|v| v * 3.0 + 1.0);
        assert_eq!(over_frames(&changed).0.to_bits(), value.to_bits());

        // Whole windows: the plain loss, bit for bit.
        let whole = random(&mut rng, &[3, frames, channels]);
        let aim = random(&mut rng, &[3, frames, channels]);
        let mut tape = Tape::<f64>::new();
        let (o, y) = (
            tape.input(whole.clone(), false),
            tape.input(aim.clone(), false),
        );
        let plain = [tape.mse(o, y), tape.smoothness(o)];
        let masked = [
            tape.mse_over_frames(o, y, &[frames; 3]),
            tape.smoothness_over_frames(o, &[frames; 3]),
        ];
        for (p, m) in plain.into_iter().zip(masked) {
            assert_eq!(tape.value(p), tape.value(m));
        }
    }
}
