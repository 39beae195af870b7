//! Training: a small model overfits a few windows; seeds reproduce bit for bit; a resumed run
//! equals an uninterrupted one; checkpoints keep everything; a source read a batch ahead
//! trains the same, and a failed read keeps the steps before it; denoising corrupts inputs as
//! asked, from the seed and the step.

use mocap_nn::{
    AdamConfig, Checkpoint, Corruption, CosineSchedule, FeatureStats, LossWeights, Model,
    ModelConfig, Rng, Trainer, Windows, evaluate,
};
use ndarray::{Array2, Array3};
use std::ops::ControlFlow;

fn small() -> ModelConfig {
    ModelConfig {
        frames: 32,
        channels: 9,
        ratios: 5,
        widths: [12, 16, 16],
        kernel: 5,
    }
}

/// Smooth random windows (sums of a few sines per channel), as standardized features look.
fn windows(count: usize, seed: u64) -> (Array3<f32>, Array3<f32>, Array2<f32>) {
    let c = small();
    let mut rng = Rng::new(seed);
    let mut x = Array3::<f32>::zeros((count, c.frames, c.channels));
    let mut y = x.clone();
    let mut z = Array2::<f32>::zeros((count, c.ratios));
    for w in 0..count {
        let ratio = rng.uniform_in(0.8, 1.8);
        z.row_mut(w).fill(ratio as f32);
        for ch in 0..c.channels {
            let (f, p, a) = (
                rng.uniform_in(0.05, 0.3),
                rng.uniform_in(0.0, 6.3),
                rng.uniform_in(0.5, 1.5),
            );
            for t in 0..c.frames {
                let v = a * (f * t as f64 + p).sin();
                x[(w, t, ch)] = v as f32;
                y[(w, t, ch)] = (v * ratio + 0.1 * ch as f64) as f32;
            }
        }
    }
    (x, y, z)
}

fn trainer(seed: u64, learning_rate: f64, batch: usize) -> Trainer {
    let adam = AdamConfig {
        learning_rate,
        ..AdamConfig::default()
    };
    Trainer::new(
        Model::new(small(), seed),
        adam,
        seed,
        batch,
        LossWeights::default(),
    )
}

fn run(trainer: &mut Trainer, data: &Windows<'_>, epochs: usize) {
    for _ in 0..epochs {
        trainer
            .train_epoch(data, |_| ControlFlow::Continue(()))
            .unwrap();
    }
}

#[test]
fn a_small_model_overfits_a_handful_of_windows() {
    let (x, y, z) = windows(4, 1);
    let data = Windows {
        x: x.view(),
        y: y.view(),
        z: z.view(),
    };
    let mut trainer = trainer(3, 3e-3, 4);
    let before = evaluate(&trainer.model, &data, 4, LossWeights::default()).unwrap();
    run(&mut trainer, &data, 400);
    let after = evaluate(&trainer.model, &data, 4, LossWeights::default()).unwrap();
    assert!(
        after.reconstruction < before.reconstruction / 100.0,
        "reconstruction loss {} -> {}: not 100 times lower",
        before.reconstruction,
        after.reconstruction
    );
}

#[test]
fn the_same_seed_gives_the_same_weights_bit_for_bit() {
    let (x, y, z) = windows(10, 2);
    let data = Windows {
        x: x.view(),
        y: y.view(),
        z: z.view(),
    };
    let mut a = trainer(5, 1e-3, 3);
    let mut b = trainer(5, 1e-3, 3);
    run(&mut a, &data, 3);
    run(&mut b, &data, 3);
    assert_eq!(a.model, b.model);
    let mut c = trainer(6, 1e-3, 3);
    run(&mut c, &data, 3);
    assert_ne!(a.model, c.model, "another seed gives other weights");
}

#[test]
fn a_run_resumed_from_a_checkpoint_equals_an_uninterrupted_one() {
    let (x, y, z) = windows(10, 3);
    let data = Windows {
        x: x.view(),
        y: y.view(),
        z: z.view(),
    };
    // With denoising and a falling learning rate: both resume where they were.
    let denoising = |mut t: Trainer| {
        t.state.corruption = Some(Corruption {
            noise: vec![0.3; 9],
            hold: 0.1,
        });
        t.state.schedule = Some(CosineSchedule {
            start: 1e-3,
            end: 1e-5,
            steps: 12,
        });
        t
    };
    let mut whole = denoising(trainer(7, 1e-3, 3));
    run(&mut whole, &data, 3);
    assert!((whole.adam.config.learning_rate - 1e-5).abs() < 1e-9);
    // The epochs' corruption is drawn on the reader's thread: the same as step by step.
    let mut by_hand = denoising(trainer(7, 1e-3, 3));
    for epoch in 0..3 {
        for batch in by_hand.epoch_order(epoch, data.len()).chunks(3) {
            by_hand.step_batch(data.batch(batch));
        }
    }
    assert_eq!(by_hand.model, whole.model);

    // Stop in the middle of the second epoch, save, load, go on.
    let mut first = denoising(trainer(7, 1e-3, 3));
    run(&mut first, &data, 1);
    let mut steps = 0;
    let (_, finished) = first
        .train_epoch(&data, |_| {
            steps += 1;
            if steps == 2 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
    assert!(!finished);
    let folder = std::env::temp_dir().join(format!("mocap-nn-resume-{}", std::process::id()));
    let path = folder.join("run.safetensors");
    let stats = FeatureStats {
        x_mean: vec![0.5; 9],
        x_std: vec![2.0; 9],
        y_mean: vec![-1.0; 9],
        y_std: vec![3.0; 9],
    };
    Checkpoint::save_trainer(&first, Some(&stats), &path).unwrap();
    let (mut resumed, loaded_stats) = Checkpoint::load(&path).unwrap().into_trainer().unwrap();
    assert_eq!(loaded_stats, Some(stats));
    assert_eq!(resumed.model, first.model);
    assert_eq!(resumed.adam, first.adam);
    assert_eq!(resumed.state, first.state);
    run(&mut resumed, &data, 2);
    assert_eq!(
        resumed.model, whole.model,
        "the resumed run differs from the uninterrupted one"
    );
    assert_eq!(resumed.adam, whole.adam);
    std::fs::remove_dir_all(folder).unwrap();
}

#[test]
fn a_weights_only_checkpoint_loads_but_cannot_resume() {
    let model = Model::<f32>::new(small(), 1);
    let folder = std::env::temp_dir().join(format!("mocap-nn-weights-{}", std::process::id()));
    let path = folder.join("w.safetensors");
    Checkpoint {
        model: model.clone(),
        stats: None,
        training: None,
    }
    .save(&path)
    .unwrap();
    let loaded = Checkpoint::load(&path).unwrap();
    assert_eq!(loaded.model, model);
    assert!(loaded.into_trainer().is_err());
    // A full checkpoint read for its weights alone has no optimizer state.
    let mut trainer = Trainer::new(
        model.clone(),
        AdamConfig::default(),
        0,
        2,
        LossWeights::default(),
    );
    let (x, y, z) = windows(2, 4);
    trainer.step(x.into_dyn(), y.into_dyn(), z.into_dyn());
    let full = folder.join("full.safetensors");
    Checkpoint::save_trainer(&trainer, None, &full).unwrap();
    let weights = Checkpoint::load_weights(&full).unwrap();
    assert_eq!(weights.model, trainer.model);
    assert!(weights.training.is_none());
    // A file of other tensors is refused with the name of what is missing.
    let other = folder.join("other.safetensors");
    let t = ndarray::ArrayD::<f32>::zeros(ndarray::IxDyn(&[2]));
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("format".into(), "mocap-nn checkpoint 1".into());
    meta.insert("config".into(), serde_json::to_string(&small()).unwrap());
    mocap_nn::safetensors::write(&other, &[("x", &t)], &meta).unwrap();
    let error = Checkpoint::load(&other).unwrap_err().to_string();
    assert!(error.contains("encoder.conv1.weight"), "{error}");
    std::fs::remove_dir_all(folder).unwrap();
}

/// A source read from somewhere that fails after a number of batches (a file gone bad).
struct FailingAfter<'a> {
    windows: Windows<'a>,
    good_batches: usize,
    served: std::sync::atomic::AtomicUsize,
}

impl mocap_nn::WindowSource for FailingAfter<'_> {
    fn len(&self) -> usize {
        self.windows.len()
    }

    fn batch(&self, indices: &[usize]) -> std::io::Result<mocap_nn::Batch> {
        let n = self
            .served
            .fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        if n >= self.good_batches {
            return Err(std::io::Error::other("the disk went away"));
        }
        Ok(self.windows.batch(indices))
    }
}

/// Batches are read one ahead on another thread: the trained steps are those of an in-memory
/// source, and a read that fails ends the epoch with the error, keeping the steps before it
/// (the run can be saved and resumed).
#[test]
fn a_streamed_source_trains_the_same_and_a_failed_read_keeps_the_steps_before() {
    let (x, y, z) = windows(12, 4);
    let data = Windows {
        x: x.view(),
        y: y.view(),
        z: z.view(),
    };
    let mut in_memory = trainer(9, 1e-3, 3);
    let mut streamed = trainer(9, 1e-3, 3);
    run(&mut in_memory, &data, 1);
    let source = FailingAfter {
        windows: data,
        good_batches: usize::MAX,
        served: 0.into(),
    };
    streamed
        .train_epoch(&source, |_| ControlFlow::Continue(()))
        .unwrap();
    assert_eq!(streamed.model, in_memory.model);

    let failing = FailingAfter {
        windows: data,
        good_batches: 2,
        served: 0.into(),
    };
    let mut cut = trainer(9, 1e-3, 3);
    let error = cut
        .train_epoch(&failing, |_| ControlFlow::Continue(()))
        .unwrap_err();
    assert!(error.to_string().contains("the disk went away"), "{error}");
    assert_eq!(
        cut.state.batch_in_epoch, 2,
        "the two good batches were trained"
    );
    assert_eq!(cut.state.global_step, 2);
    assert_eq!(cut.state.epoch, 0, "the epoch did not end");
}

/// Denoising corrupts each window by its own share of the noise (uniform in 0 to 1, so the
/// variance is a third of the largest), holds frames at the rate asked, and draws the same
/// corruption from the same generator.
#[test]
fn corruption_adds_the_noise_asked_and_holds_frames() {
    let (windows, frames, channels) = (400, 50, 3);
    let clean = ndarray::Array3::<f32>::from_shape_fn((windows, frames, channels), |(w, t, c)| {
        (w * 1000 + t * 10 + c) as f32
    })
    .into_dyn();
    let noise = Corruption {
        noise: vec![0.0, 0.5, 2.0],
        hold: 0.0,
    };
    let mut noisy = clean.clone();
    noise.apply(&mut noisy, &mut Rng::new(5));
    let mut again = clean.clone();
    noise.apply(&mut again, &mut Rng::new(5));
    assert_eq!(noisy, again, "the same draws give the same corruption");
    let difference = &noisy - &clean;
    for (c, &deviation) in noise.noise.iter().enumerate() {
        let values = difference.index_axis(ndarray::Axis(2), c);
        let variance =
            values.iter().map(|&d| f64::from(d).powi(2)).sum::<f64>() / values.len() as f64;
        let expected = f64::from(deviation).powi(2) / 3.0;
        assert!(
            (variance - expected).abs() <= 0.1 * expected + 1e-12,
            "channel {c}: variance {variance}, expected {expected}"
        );
    }
    let hold = Corruption {
        noise: vec![0.0; 3],
        hold: 0.2,
    };
    let mut held = clean.clone();
    hold.apply(&mut held, &mut Rng::new(6));
    let repeats = (0..windows)
        .flat_map(|w| (1..frames).map(move |t| (w, t)))
        .filter(|&(w, t)| held[[w, t, 0]].to_bits() == held[[w, t - 1, 0]].to_bits())
        .count();
    let share = repeats as f64 / (windows * (frames - 1)) as f64;
    assert!((share - 0.2).abs() < 0.02, "{share} of frames held");
    // A held frame repeats a real one: values never leave the clean window's.
    for w in 0..windows {
        for t in 0..frames {
            let first = held[[w, t, 0]];
            let source = (first as usize % 1000) / 10;
            assert!(source <= t);
            assert_eq!(held[[w, t, 2]].to_bits(), clean[[w, source, 2]].to_bits());
        }
    }
}
