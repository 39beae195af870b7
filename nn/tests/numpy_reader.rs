//! A checkpoint read by someone else: `tools/python/forward_numpy.py` parses our
//! `.safetensors` by hand and runs the network in NumPy with PyTorch's conventions; its
//! output must be ours. (`nn/benches/torch_train_step.py --compare` does the same with
//! PyTorch itself, which is too large to install for every CI run.)

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_nn::{Checkpoint, Model, ModelConfig, Rng, Tape, safetensors};
use ndarray::{ArrayD, IxDyn};
use std::path::Path;
use std::process::Command;

fn numpy_available(test: &str) -> bool {
    mocap_data::tool_runs(
        test,
        "python3",
        &["-c", "import numpy"],
        "needs python3 with numpy (python3 -m pip install numpy; .ci/run installs it)",
    )
}

#[test]
fn numpy_computes_our_output_from_our_checkpoint() {
    if !numpy_available("numpy_computes_our_output_from_our_checkpoint") {
        return;
    }
    let config = ModelConfig {
        frames: 24,
        channels: 7,
        ratios: 5,
        widths: [4, 6, 8],
        kernel: 5,
    };
    let model = Model::<f32>::new(config, 3);
    let mut rng = Rng::new(4);
    let x = ArrayD::from_shape_simple_fn(IxDyn(&[2, 24, 7]), || rng.normal() as f32);
    let z = ArrayD::from_shape_simple_fn(IxDyn(&[2, 5]), || rng.uniform_in(0.8, 1.8) as f32);
    let mut tape = Tape::new();
    let vars = model.record(&mut tape, false);
    let (xv, zv) = (tape.input(x.clone(), false), tape.input(z.clone(), false));
    let (_, out) = model.forward(&mut tape, &vars, xv, zv);
    let output = tape.value(out).to_owned();

    let folder = std::env::temp_dir().join(format!("mocap-nn-numpy-{}", std::process::id()));
    let (checkpoint, sample) = (
        folder.join("model.safetensors"),
        folder.join("sample.safetensors"),
    );
    Checkpoint {
        model,
        stats: None,
        training: None,
    }
    .save(&checkpoint)
    .unwrap();
    safetensors::write(
        &sample,
        &[("x", &x), ("z", &z), ("output", &output)],
        &Default::default(),
    )
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/python/forward_numpy.py");
    let run = Command::new("python3")
        .arg(script)
        .arg(&checkpoint)
        .arg(&sample)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = String::from_utf8(run.stdout).unwrap();
    let [difference, largest] = mocap_data::difference_and_largest(&text);
    assert!(largest > 0.1, "the output is not trivially zero: {text}");
    assert!(
        difference < 1e-5 * largest.max(1.0),
        "NumPy differs from us by {difference} (largest value {largest})"
    );
    std::fs::remove_dir_all(folder).unwrap();
}
