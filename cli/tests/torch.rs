//! PyTorch as the distributed engine (`tools/python/train_torch.py`), tested on CPU: from the
//! same initial checkpoint and the same batches it trains the weights `mocap train` trains (to
//! float32 rounding), alone or as two DistributedDataParallel processes; its checkpoint loads
//! in `retarget --model` and `eval --model` and computes what PyTorch computes; and
//! `tools/python/export_onnx.py` exports one that onnxruntime runs to our own output. And
//! `mocap_torch.load_denoiser` runs a denoiser file to `mocap_nn::Denoiser`'s answers.
//!
//! `.ci/run` installs PyTorch, safetensors, onnx and onnxruntime; elsewhere the test says it
//! was skipped without them.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::cli_ok;
use mocap_nn::{Checkpoint, Denoiser, DenoiserConfig, Rng, Tape};
use ndarray::{ArrayD, IxDyn};

const TEST: &str = "pytorch_trains_our_network_into_our_checkpoints";

fn python_available() -> bool {
    mocap_data::tool_runs(
        TEST,
        "python3",
        &["-c", "import torch, safetensors, numpy, onnx, onnxruntime"],
        "needs python3 with torch, safetensors, numpy, onnx and onnxruntime (pip install \
         torch safetensors numpy onnx onnxruntime; .ci/run installs them)",
    )
}

fn tool(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../tools/python/{name}"))
}

/// Runs a Python tool; its standard output.
fn python(args: &[&str]) -> String {
    let out = Command::new("python3").args(args).output().unwrap();
    assert!(
        out.status.success(),
        "python3 {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The largest difference between two checkpoints' tensors, over the largest value.
fn apart(a: &str, b: &str) -> f64 {
    let load = |p: &str| Checkpoint::load(Path::new(p)).unwrap();
    let (a, b) = (load(a), load(b));
    assert_eq!(a.model.config, b.model.config);
    let mut worst: f64 = 0.0;
    for (x, y) in a
        .model
        .params
        .tensors()
        .iter()
        .zip(b.model.params.tensors())
    {
        let scale = y.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-3);
        let difference = x.iter().zip(y).fold(0f32, |m, (p, q)| m.max((p - q).abs()));
        worst = worst.max(f64::from(difference / scale));
    }
    worst
}

#[test]
fn pytorch_trains_our_network_into_our_checkpoints() {
    let Some(data) = mocap_data::mocap_data(TEST) else {
        return;
    };
    if !python_available() {
        return;
    }
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("torch");
    std::fs::create_dir_all(&dir).unwrap();
    let path = |name: &str| dir.join(name).display().to_string();
    let dataset = path("dataset");
    // The walk (162 frames) is padded to a window, and its rows come first (clips are taken
    // in the order of their paths): both trainers must leave its held frames out of the loss
    // alike. The swim is held out to validate.
    let clips = dir.join("clips");
    std::fs::create_dir_all(&clips).unwrap();
    for (name, clip) in [
        ("1-walk", "fixtures/cmu21_walk"),
        ("2-kick", "cmu21/content/kick"),
        ("3-swim", "cmu21/content/swim"),
    ] {
        std::fs::copy(
            data.join(format!("{clip}.bvh")),
            clips.join(format!("{name}.bvh")),
        )
        .unwrap();
    }
    cli_ok(&[
        "prepare",
        clips.to_str().unwrap(),
        "--out",
        &dataset,
        "--validation",
        "0",
        "--hold-out",
        "swim",
        "--force",
    ]);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(Path::new(&dataset).join("manifest.json")).unwrap())
            .unwrap();
    let first_training = manifest["windows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["split"] == "training")
        .unwrap();
    assert_eq!(first_training["frames"], 162, "{first_training}");
    let train_torch = tool("train_torch.py").display().to_string();
    // train_torch.py on the dataset into `out` (after `launcher`: torchrun's, or none), with
    // the step settings `mocap train` is given below, and `extra`.
    // Returns its report, the last line of its output.
    let train_in_torch = |launcher: &[&str], out: &str, extra: &[&str]| -> serde_json::Value {
        let mut args = launcher.to_vec();
        args.extend([train_torch.as_str(), dataset.as_str(), "--out", out]);
        args.extend(["--batch", "4", "--lr", "1e-3", "--threads", "1"]);
        args.extend_from_slice(extra);
        let stdout = python(&args);
        serde_json::from_str(stdout.lines().last().unwrap_or_default()).unwrap()
    };
    // The initial weights, from PyTorch, for both trainers.
    let init = path("init.safetensors");
    train_in_torch(
        &[],
        &init,
        &["--widths", "8,8,8", "--steps", "0", "--max-windows", "16"],
    );

    // One epoch each, from the same start on the same batches: one step (its loss is the
    // initial weights' on one batch), then four. Float32 rounding apart: our loss sums its
    // 66,240 squares one after the other, PyTorch's pairwise (1.7e-5 apart on the first
    // step), and Adam's steps carry the rounding on.
    let ours = path("ours.safetensors");
    let theirs = path("torch.safetensors");
    for windows in ["4", "16"] {
        let report: serde_json::Value = serde_json::from_slice(&cli_ok(&[
            "train",
            &dataset,
            "--out",
            &ours,
            "--resume",
            &init,
            "--epochs",
            "1",
            "--lr",
            "1e-3",
            "--max-windows",
            windows,
            "--json",
            "--force",
        ]))
        .unwrap();
        let log = path("torch-steps.jsonl");
        let their_report = train_in_torch(
            &[],
            &theirs,
            &[
                "--resume",
                &init,
                "--epochs",
                "1",
                "--adam",
                "single",
                "--log",
                &log,
                "--max-windows",
                windows,
            ],
        );
        let steps: Vec<f64> = std::fs::read_to_string(&log)
            .unwrap()
            .lines()
            .map(|l| {
                serde_json::from_str::<serde_json::Value>(l).unwrap()["total"]
                    .as_f64()
                    .unwrap()
            })
            .collect();
        assert_eq!(report["steps"].as_u64().unwrap() as usize, steps.len());
        let their_mean = steps.iter().sum::<f64>() / steps.len() as f64;
        let our_mean = report["training_loss"]["total"].as_f64().unwrap();
        let loss = (their_mean - our_mean).abs() / our_mean;
        let weights = apart(&theirs, &ours);
        mocap_data::note(
            TEST,
            &format!(
                "{} steps: PyTorch's training loss {loss:.1e} from ours (relative), its weights \
                 {weights:.1e} (relative to each tensor's largest)",
                steps.len()
            ),
        );
        assert!(
            loss < 1e-4,
            "training loss: PyTorch {their_mean}, ours {our_mean}"
        );
        // A wrong step (Adam's bias correction, epsilon, the loss's weights) is lr over the
        // weights' scale apart: 1e-2.
        assert!(weights < 1e-4, "PyTorch's weights are {weights} from ours");
        // Validation in the same two groups (here the swim, held out, and no other), on the
        // same windows, to the same loss.
        for group in ["validation_held_out", "validation_other"] {
            assert_eq!(
                their_report[group]["windows"], report[group]["windows"],
                "{group}: {their_report} against {report}"
            );
        }
        assert!(
            report["validation_held_out"]["windows"].as_u64().unwrap() > 0,
            "{report}"
        );
        assert!(
            their_report["validation_other"]["loss"].is_null(),
            "{their_report}"
        );
        let (theirs_held, ours_held) = (
            their_report["validation_held_out"]["loss"]
                .as_f64()
                .unwrap(),
            report["validation_held_out"]["loss"]["total"]
                .as_f64()
                .unwrap(),
        );
        assert!(
            (theirs_held - ours_held).abs() < 1e-4 * ours_held,
            "validation of the held-out swim: PyTorch {theirs_held}, ours {ours_held}"
        );
    }

    // Two processes (DistributedDataParallel over gloo), each half of every batch: the same
    // steps.
    let distributed = path("ddp.safetensors");
    let one_epoch = ["--resume", &init, "--epochs", "1", "--max-windows", "16"];
    train_in_torch(
        &[
            "-m",
            "torch.distributed.run",
            "--nproc_per_node=2",
            "--master_port=29517",
        ],
        &distributed,
        &[&one_epoch[..], &["--adam", "single"]].concat(),
    );
    let ddp = apart(&distributed, &ours);
    assert!(ddp < 1e-4, "two processes' weights are {ddp} from ours");
    // PyTorch's fused Adam (its fastest, the default) trains too, and as near.
    let fused = path("fused.safetensors");
    train_in_torch(&[], &fused, &one_epoch);
    let fused_apart = apart(&fused, &ours);
    mocap_data::note(
        TEST,
        &format!("two processes: {ddp:.1e} from ours; fused Adam: {fused_apart:.1e}"),
    );
    assert!(fused_apart < 1e-4, "fused Adam is {fused_apart} from ours");

    // --leave-out in both trainers leaves the same rows: the walk's out, the first 16 of the
    // kick's in. The same steps, and not the steps on the walk.
    let (ours_left, theirs_left) = (
        path("ours-left.safetensors"),
        path("torch-left.safetensors"),
    );
    let left_epoch = [&one_epoch[..], &["--leave-out", "1-walk"]].concat();
    cli_ok(
        &[
            &[
                "train", &dataset, "--out", &ours_left, "--lr", "1e-3", "--force",
            ],
            &left_epoch[..],
        ]
        .concat(),
    );
    train_in_torch(
        &[],
        &theirs_left,
        &[&left_epoch[..], &["--adam", "single"]].concat(),
    );
    let left = apart(&theirs_left, &ours_left);
    assert!(
        left < 1e-4,
        "with --leave-out, PyTorch's weights are {left} from ours"
    );
    let walk_left_out = apart(&ours_left, &ours);
    assert!(
        walk_left_out > 1e-3,
        "with the walk left out, the weights are only {walk_left_out} from those trained on it"
    );

    // PyTorch's checkpoint is ours: retarget and eval load it, and resume goes on from it.
    let clip = data.join("fixtures/cmu21_walk.bvh");
    let out = path("walk.bvh");
    cli_ok(&[
        "retarget",
        clip.to_str().unwrap(),
        "--out",
        &out,
        "--model",
        &theirs,
        "--iterations",
        "2",
        "--legs",
        "1.2",
        "--force",
    ]);
    cli_ok(&[
        "eval",
        clip.to_str().unwrap(),
        "--model",
        &theirs,
        "--iterations",
        "2",
        "--legs",
        "1.2",
        "--json",
    ]);
    let checkpoint = Checkpoint::load(Path::new(&theirs)).unwrap();
    let state = &checkpoint.training.as_ref().unwrap().1;
    assert_eq!((state.epoch, state.global_step), (1, 4));

    // The learning-rate schedule and denoising, set by the same flags: the same state in
    // both checkpoints; with the schedule alone, the same steps.
    let state_of = |p: &str| Checkpoint::load(Path::new(p)).unwrap().training.unwrap().1;
    let flags = ["--lr", "1e-3", "--lr-end", "1e-5", "--max-windows", "16"];
    let (ours_cosine, theirs_cosine) = (
        path("ours-cosine.safetensors"),
        path("torch-cosine.safetensors"),
    );
    // One epoch of `mocap train` from the initial weights into `out`, with `extra`.
    let train_ours = |out: &str, extra: &[&str]| {
        let start = [
            "train", &dataset, "--out", out, "--resume", &init, "--epochs", "1",
        ];
        cli_ok(&[&start[..], &["--force"], extra].concat())
    };
    train_ours(&ours_cosine, &flags);
    train_in_torch(
        &[],
        &theirs_cosine,
        &[&one_epoch[..], &flags[2..], &["--adam", "single"]].concat(),
    );
    assert_eq!(
        state_of(&ours_cosine).schedule,
        state_of(&theirs_cosine).schedule
    );
    assert!(state_of(&ours_cosine).schedule.is_some());
    let cosine_apart = apart(&theirs_cosine, &ours_cosine);
    assert!(
        cosine_apart < 1e-4,
        "with the schedule, PyTorch's weights are {cosine_apart} from ours"
    );
    let denoise = ["--noise-cm", "1", "--hold", "0.1"];
    let (ours_noisy, theirs_noisy) = (
        path("ours-noisy.safetensors"),
        path("torch-noisy.safetensors"),
    );
    train_ours(&ours_noisy, &[&flags[..], &denoise].concat());
    train_in_torch(
        &[],
        &theirs_noisy,
        &[&one_epoch[..], &flags[2..], &denoise].concat(),
    );
    let (a, b) = (state_of(&ours_noisy), state_of(&theirs_noisy));
    assert!(a.corruption.is_some());
    assert_eq!((a.corruption, a.schedule), (b.corruption, b.schedule));
    // Each goes on from the other's denoising checkpoint.
    let two_epochs = ["--epochs", "2", "--max-windows", "16"];
    let on_theirs = path("on-theirs.safetensors");
    cli_ok(
        &[
            &[
                "train",
                &dataset,
                "--out",
                &on_theirs,
                "--resume",
                &theirs_noisy,
                "--force",
            ][..],
            &two_epochs,
            &denoise,
        ]
        .concat(),
    );
    let on_ours = path("on-ours.safetensors");
    train_in_torch(
        &[],
        &on_ours,
        &[&["--resume", &ours_noisy][..], &two_epochs, &denoise].concat(),
    );
    // PyTorch's corruption has the distribution of ours (nn/src/train.rs tests it there):
    // noise of variance deviation^2 / 3 (a share uniform in 0 to 1), frames held at the rate
    // asked, in runs; the same draws for the same (seed, step) whatever the processes.
    let check = python(&[
        "-c",
        &format!(
            "import sys; sys.path.insert(0, {:?}); import torch, mocap_torch as m\n\
             x = torch.zeros(3000, 240, 3)\n\
             y = m.corrupt(x, {{'noise': [1.0, 2.0, 0.0], 'hold': 0.0}}, 0, 5)\n\
             v = y.pow(2).mean(dim=(0, 1))\n\
             f = torch.arange(240.0)[None, :, None].expand(3000, 240, 1).contiguous()\n\
             h = m.corrupt(f, {{'noise': [0.0], 'hold': 0.25}}, 0, 5)\n\
             rate = (h[:, 1:] == h[:, :-1]).float().mean()\n\
             a = m.corrupt(x[:8], {{'noise': [1.0, 1.0, 1.0], 'hold': 0.3}}, 3, 9)\n\
             b = [m.corrupt(x[r:8:2], {{'noise': [1.0, 1.0, 1.0], 'hold': 0.3}}, 3, 9, r, 2) for r in (0, 1)]\n\
             same = bool(torch.equal(a[0::2], b[0]) and torch.equal(a[1::2], b[1]))\n\
             again = bool(torch.equal(a, m.corrupt(x[:8], {{'noise': [1.0, 1.0, 1.0], 'hold': 0.3}}, 3, 9)))\n\
             other = not torch.equal(a, m.corrupt(x[:8], {{'noise': [1.0, 1.0, 1.0], 'hold': 0.3}}, 3, 10))\n\
             print(float(v[0]), float(v[1]), float(v[2]), float(rate), same, again, other)",
            tool("").display().to_string()
        ),
    ]);
    let fields: Vec<&str> = check.split_whitespace().collect();
    let number = |i: usize| fields[i].parse::<f64>().unwrap();
    assert!((number(0) - 1.0 / 3.0).abs() < 0.01, "{check}");
    assert!((number(1) - 4.0 / 3.0).abs() < 0.04, "{check}");
    assert!(number(2) == 0.0, "{check}");
    assert!((number(3) - 0.25).abs() < 0.01, "{check}");
    assert_eq!(&fields[4..], ["True", "True", "True"], "{check}");

    // Its network computes in our forward pass what onnxruntime computes from the ONNX export.
    let model = checkpoint.model;
    let mut rng = Rng::new(5);
    let c = &model.config;
    let x = ArrayD::from_shape_simple_fn(IxDyn(&[3, c.frames, c.channels]), || rng.normal() as f32);
    let z = ArrayD::from_shape_simple_fn(IxDyn(&[3, 5]), || rng.uniform_in(0.8, 1.8) as f32);
    let mut tape = Tape::new();
    let vars = model.record(&mut tape, false);
    let (xv, zv) = (tape.input(x.clone(), false), tape.input(z.clone(), false));
    let (_, output) = model.forward(&mut tape, &vars, xv, zv);
    let output = tape.value(output).to_owned();
    let sample = dir.join("sample.safetensors");
    mocap_nn::safetensors::write(
        &sample,
        &[("x", &x), ("z", &z), ("output", &output)],
        &Default::default(),
    )
    .unwrap();
    let onnx = path("model.onnx");
    let text = python(&[
        tool("export_onnx.py").to_str().unwrap(),
        &theirs,
        &onnx,
        "--check",
        sample.to_str().unwrap(),
    ]);
    let [difference, largest] = mocap_data::difference_and_largest(&text);
    assert!(largest > 0.01, "the output is not trivially zero: {text}");
    assert!(
        difference < 1e-5 * largest.max(1.0),
        "onnxruntime differs from our forward pass by {difference} (largest {largest})"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Clean motion of `channels` channels (a few slow sines each) plus noise correlated across
/// channels (each channel's draws mixed with its neighbour's), `frames` long.
fn noisy_motion(frames: usize, channels: usize, noise: f64, seed: u64) -> ndarray::Array2<f32> {
    let mut rng = Rng::new(seed);
    let parts: Vec<[f64; 3]> = (0..channels * 3)
        .map(|_| {
            [
                rng.uniform_in(2.0, 8.0),
                rng.uniform_in(0.2, 3.0),
                rng.uniform_in(0.0, 6.3),
            ]
        })
        .collect();
    let mut out = ndarray::Array2::<f32>::zeros((frames, channels));
    for t in 0..frames {
        let draws: Vec<f64> = (0..channels).map(|_| rng.normal()).collect();
        for c in 0..channels {
            let time = t as f64 / 60.0;
            let clean: f64 = parts[c * 3..c * 3 + 3]
                .iter()
                .map(|[a, hz, phase]| a * (std::f64::consts::TAU * hz * time + phase).sin())
                .sum();
            let mixed = draws[c] + 0.6 * draws[(c + 1) % channels];
            out[[t, c]] = (clean + 10.0 * c as f64 + noise * mixed) as f32;
        }
    }
    out
}

#[test]
fn pytorch_runs_our_denoiser_to_our_answers() {
    const THIS: &str = "pytorch_runs_our_denoiser_to_our_answers";
    if !mocap_data::tool_runs(
        THIS,
        "python3",
        &["-c", "import torch, safetensors, numpy"],
        "needs python3 with torch, safetensors and numpy (.ci/run installs them)",
    ) {
        return;
    }
    let dir = std::env::temp_dir().join(format!("mocap-torch-denoiser-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let channels = 12;
    let fitting = noisy_motion(4000, channels, 0.0, 1);
    let mean = fitting.mean_axis(ndarray::Axis(0)).unwrap().to_vec();
    let std = fitting.std_axis(ndarray::Axis(0), 0.0).to_vec();
    let windows: Vec<_> = (0..20)
        .map(|w| {
            let rows = ndarray::Slice::from(w * 200..(w + 1) * 200);
            (fitting.slice_axis(ndarray::Axis(0), rows), 200)
        })
        .collect();
    // A bank alone, a bank with a deep branch reading the noise level and detrended values
    // (its weights drawn at random, so that every part of it counts), and one filter.
    let bank = DenoiserConfig {
        channels,
        linear_kernel: 9,
        layers: 0,
        width: 0,
        kernel: 3,
        noise_input: false,
        levels: vec![0.05, 0.2, 0.5, 1.0],
        detrend: false,
    };
    let deep = DenoiserConfig {
        layers: 3,
        width: 6,
        noise_input: true,
        detrend: true,
        ..bank.clone()
    };
    let one = DenoiserConfig {
        levels: vec![],
        ..bank.clone()
    };
    // White noise, a clip too short for the spectrum, a clean one, and noise smoothed over 3
    // frames (binomial weights, as capture filtered on the way carries it), whose
    // covariances over lags the bank's choice reads.
    let smoothed = {
        let mut clip = noisy_motion(600, channels, 0.0, 10);
        let mut rng = Rng::new(12);
        let white = ndarray::Array2::from_shape_fn((602, channels), |_| rng.normal());
        for ((t, c), v) in clip.indexed_iter_mut() {
            let smooth = white[[t, c]] + 2.0 * white[[t + 1, c]] + white[[t + 2, c]];
            *v += (0.3 * smooth) as f32;
        }
        let lags = mocap_nn::noise_lag_covariances(clip.view(), 4);
        let (at_0, at_1) = (lags[0].diag().sum(), lags[1].diag().sum());
        assert!(
            at_1 > 0.3 * at_0,
            "the smoothed noise reads {at_1} at lag 1 of {at_0}"
        );
        clip
    };
    let clips = [
        noisy_motion(300, channels, 0.5, 7),
        noisy_motion(50, channels, 0.2, 8),
        noisy_motion(700, channels, 0.0, 9),
        smoothed,
    ];
    for (name, config) in [("bank", bank), ("deep", deep), ("one", one)] {
        let mut model = Denoiser::<f32>::new(config.clone(), mean.clone(), std.clone(), 4);
        model.fit_linear_branch(&windows, 0.1, 1).unwrap();
        let mut rng = Rng::new(11);
        let filters = config.levels.len().max(1);
        for tensor in model.params.tensors_mut().iter_mut().skip(2 * filters) {
            tensor.mapv_inplace(|_| 0.3 * rng.normal() as f32);
        }
        let file = dir.join(format!("{name}.safetensors"));
        model.save(&file, "{}").unwrap();
        let answers: Vec<ndarray::ArrayD<f32>> = clips
            .iter()
            .map(|clip| model.denoise(clip.view()).into_dyn())
            .collect();
        let inputs: Vec<ndarray::ArrayD<f32>> =
            clips.iter().map(|c| c.clone().into_dyn()).collect();
        let names: Vec<String> = (0..clips.len())
            .flat_map(|i| [format!("clip{i}"), format!("answer{i}")])
            .collect();
        let tensors: Vec<(&str, &ndarray::ArrayD<f32>)> = (0..clips.len())
            .flat_map(|i| {
                [
                    (names[2 * i].as_str(), &inputs[i]),
                    (names[2 * i + 1].as_str(), &answers[i]),
                ]
            })
            .collect();
        let sample = dir.join(format!("{name}-sample.safetensors"));
        mocap_nn::safetensors::write(&sample, &tensors, &Default::default()).unwrap();
        let text = python(&[
            "-c",
            &format!(
                "import sys; sys.path.insert(0, {:?}); import torch, mocap_torch as m\n\
                 from safetensors.torch import load_file\n\
                 d = m.load_denoiser({:?}); s = load_file({:?})\n\
                 diff = max(float((d.denoise(s[f'clip{{i}}']) - s[f'answer{{i}}']).abs().max()) for i in range({}))\n\
                 moved = max(float((s[f'answer{{i}}'] - s[f'clip{{i}}']).abs().max()) for i in range({}))\n\
                 print(diff, moved)",
                tool("").display().to_string(),
                file.display().to_string(),
                sample.display().to_string(),
                clips.len(),
                clips.len()
            ),
        ]);
        let [difference, moved] = mocap_data::difference_and_largest(&text);
        eprintln!("{name}: PyTorch against ours {difference} cm, the answer moves {moved}");
        assert!(moved > 0.05, "{name}: the denoiser moves the clips: {text}");
        assert!(
            difference < 1e-4 * moved.max(1.0),
            "{name}: PyTorch's denoiser differs from ours by {difference} cm (ours moves {moved})"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
