//! The paper's network on this machine: one training step at batch 32 (forward, backward,
//! Adam), the same without Adam, forward passes at batch 1 and 32, the decoder's forward and
//! backward at batch 1 (the latent optimizer's inner loop); then peak memory.
//! `benches/torch_train_step.py` measures PyTorch on the same network, batch and threads.
//!
//! `cargo bench -p mocap-nn --bench train_step [-- --steps N --out FOLDER --forward-only]`
//! With `--forward-only`, the forward passes alone (the PyTorch script takes the same flag).
//! With `--out`, it also writes a checkpoint of the initial weights and one input/output pair
//! (`.npy`-free: safetensors) that the PyTorch script compares against (`--compare FOLDER`).

use mocap_nn::{
    AdamConfig, Checkpoint, LossWeights, Model, ModelConfig, Rng, Tape, Trainer, training_loss,
};
use ndarray::{ArrayD, IxDyn};
use std::time::Instant;

fn median(mut times: Vec<f64>) -> f64 {
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn peak_memory_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kib| kib / 1024.0)
}

fn random(rng: &mut Rng, shape: &[usize]) -> ArrayD<f32> {
    ArrayD::from_shape_simple_fn(IxDyn(shape), || rng.normal() as f32)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let steps: usize = value("--steps").and_then(|s| s.parse().ok()).unwrap_or(10);
    let out = value("--out").map(std::path::PathBuf::from);

    let config = ModelConfig::paper();
    let (frames, channels, ratios) = (config.frames, config.channels, config.ratios);
    let start = Instant::now();
    let model = Model::<f32>::new(config.clone(), 0);
    println!(
        "model: {} parameters, initialized in {:.2} s; threads: {} (rayon), MATMUL_NUM_THREADS={}",
        model.params.count(),
        start.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
        std::env::var("MATMUL_NUM_THREADS").unwrap_or_else(|_| "unset (all cores)".into())
    );
    let mut rng = Rng::new(1);
    let batch = 32;
    let x = random(&mut rng, &[batch, frames, channels]);
    let y = random(&mut rng, &[batch, frames, channels]);
    let z =
        ArrayD::from_shape_simple_fn(IxDyn(&[batch, ratios]), || rng.uniform_in(0.8, 1.8) as f32);

    if let Some(folder) = &out {
        let path = folder.join("initial.safetensors");
        Checkpoint {
            model: model.clone(),
            stats: None,
            training: None,
        }
        .save(&path)
        .expect("write checkpoint");
        let mut tape = Tape::new();
        let vars = model.record(&mut tape, false);
        let (xv, zv) = (tape.input(x.clone(), false), tape.input(z.clone(), false));
        let (_, output) = model.forward(&mut tape, &vars, xv, zv);
        let output = tape.value(output).to_owned();
        let sample = folder.join("sample.safetensors");
        mocap_nn::safetensors::write(
            &sample,
            &[("x", &x), ("z", &z), ("output", &output)],
            &Default::default(),
        )
        .expect("write sample");
        println!("wrote {} and {}", path.display(), sample.display());
    }

    // Forward only.
    for forward_batch in [1usize, 32] {
        let xb = x
            .slice_axis(ndarray::Axis(0), ndarray::Slice::from(0..forward_batch))
            .to_owned();
        let zb = z
            .slice_axis(ndarray::Axis(0), ndarray::Slice::from(0..forward_batch))
            .to_owned();
        let times: Vec<f64> = (0..steps + 1)
            .map(|_| {
                let t = Instant::now();
                let mut tape = Tape::new();
                let vars = model.record(&mut tape, false);
                let (xv, zv) = (tape.input(xb.clone(), false), tape.input(zb.clone(), false));
                let (_, output) = model.forward(&mut tape, &vars, xv, zv);
                std::hint::black_box(tape.value(output).len());
                t.elapsed().as_secs_f64()
            })
            .skip(1)
            .collect();
        println!(
            "forward, batch {forward_batch:>2}: {:8.1} ms (median of {steps})",
            median(times) * 1e3
        );
    }

    // `--forward-only`: the forward figures alone, quick enough to alternate with PyTorch's
    // run by run on a machine whose speed wanders.
    if args.iter().any(|a| a == "--forward-only") {
        println!("peak memory: {:.0} MiB", peak_memory_mib());
        return;
    }

    // Forward + backward without the update.
    let times: Vec<f64> = (0..steps + 1)
        .map(|_| {
            let t = Instant::now();
            let mut tape = Tape::new();
            let vars = model.record(&mut tape, true);
            let (xv, yv, zv) = (
                tape.input(x.clone(), false),
                tape.input(y.clone(), false),
                tape.input(z.clone(), false),
            );
            let (_, output) = model.forward(&mut tape, &vars, xv, zv);
            let (loss, _, _) = training_loss(&mut tape, output, yv, LossWeights::default());
            let grads = tape.backward(loss);
            std::hint::black_box(grads.get(vars.params[0]).map(ArrayD::len));
            t.elapsed().as_secs_f64()
        })
        .skip(1)
        .collect();
    println!(
        "forward + backward, batch 32: {:8.1} ms",
        median(times) * 1e3
    );

    // The decoder alone at batch 1, forward and backward to its input with the weights
    // frozen: the latent optimizer's inner loop.
    let one = |a: &ArrayD<f32>| {
        a.slice_axis(ndarray::Axis(0), ndarray::Slice::from(0..1))
            .to_owned()
    };
    let (x1, y1, z1) = (one(&x), one(&y), one(&z));
    let latent = {
        let mut tape = Tape::new();
        let vars = model.record(&mut tape, false);
        let (xv, zv) = (tape.input(x1, false), tape.input(z1, false));
        let latent = model.encode(&mut tape, &vars, xv, zv);
        tape.value(latent).to_owned()
    };
    let times: Vec<f64> = (0..steps + 1)
        .map(|_| {
            let t = Instant::now();
            let mut tape = Tape::new();
            let vars = model.record(&mut tape, false);
            let lv = tape.input(latent.clone(), true);
            let output = model.decode(&mut tape, &vars, lv);
            let target = tape.input(y1.clone(), false);
            let loss = tape.mse(output, target);
            let grads = tape.backward(loss);
            std::hint::black_box(grads.get(lv).map(ArrayD::len));
            t.elapsed().as_secs_f64()
        })
        .skip(1)
        .collect();
    println!(
        "decoder forward + backward, batch 1: {:8.1} ms",
        median(times) * 1e3
    );

    // A whole training step.
    let mut trainer = Trainer::new(
        model,
        AdamConfig::default(),
        0,
        batch,
        LossWeights::default(),
    );
    let times: Vec<f64> = (0..steps + 1)
        .map(|_| {
            let t = Instant::now();
            trainer.step(x.clone(), y.clone(), z.clone());
            t.elapsed().as_secs_f64()
        })
        .skip(1)
        .collect();
    println!(
        "training step (forward, backward, Adam), batch 32: {:8.1} ms",
        median(times) * 1e3
    );
    println!("peak memory: {:.0} MiB", peak_memory_mib());
}
