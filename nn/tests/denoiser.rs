//! The denoiser: its gradient equals central differences; untrained it returns its input or
//! its Gaussian smoothing; trained on noisy smooth signals it cleans them better than the
//! smoothing it started from; a bank's risk estimate is the error it stands for, and by it a
//! bank follows motion faster than it was solved on; the noise's covariance is read from a
//! noisy clip; a saved denoiser loads to the same answers, and other files are refused.

use mocap_nn::{
    AdamConfig, BankBlend, Checkpoint, Denoiser, DenoiserConfig, DenoiserTraining, Model,
    ModelConfig, Parameters, Rng, Tape, mean_joint_distance, noise_covariance, noise_estimate,
    noise_lag_covariances,
};
use ndarray::{Array2, ArrayD, IxDyn};

fn small() -> DenoiserConfig {
    DenoiserConfig {
        channels: 6,
        linear_kernel: 5,
        layers: 3,
        width: 5,
        kernel: 3,
        noise_input: false,
        levels: vec![],
        detrend: false,
    }
}

fn random(rng: &mut Rng, shape: &[usize], scale: f64) -> ArrayD<f64> {
    ArrayD::from_shape_simple_fn(IxDyn(shape), || scale * rng.normal())
}

/// `count` windows of smooth signals (a few sines a channel, as joints move), in cm.
fn smooth_windows(count: usize, frames: usize, channels: usize, seed: u64) -> Array2<f32> {
    let mut rng = Rng::new(seed);
    let mut out = Array2::<f32>::zeros((count * frames, channels));
    for w in 0..count {
        for c in 0..channels {
            let parts: Vec<(f64, f64, f64)> = (0..3)
                .map(|_| {
                    (
                        rng.uniform_in(1.0, 5.0),
                        rng.uniform_in(0.2, 1.5),
                        rng.uniform_in(0.0, 6.3),
                    )
                })
                .collect();
            let offset = rng.uniform_in(-20.0, 20.0);
            for t in 0..frames {
                let time = t as f64 / 60.0;
                let value: f64 = parts
                    .iter()
                    .map(|(a, hz, phase)| a * (std::f64::consts::TAU * hz * time + phase).sin())
                    .sum();
                out[[w * frames + t, c]] = (offset + value) as f32;
            }
        }
    }
    out
}

#[test]
fn the_denoisers_gradient_matches_central_differences() {
    for seed in 0..6u64 {
        let mut rng = Rng::new(seed);
        // Plain, reading the noise level, and with a bank of linear filters (frozen: off the
        // tape, so without gradients).
        let config = DenoiserConfig {
            noise_input: seed % 3 == 1,
            levels: if seed % 3 == 2 {
                vec![0.2, 0.9, 1.5]
            } else {
                vec![]
            },
            ..small()
        };
        let channels = config.channels;
        let mean: Vec<f32> = (0..channels).map(|c| c as f32 - 2.0).collect();
        let std: Vec<f32> = (0..channels).map(|c| 0.5 + c as f32 * 0.3).collect();
        let mut model = Denoiser::<f64>::new(config, mean, std, seed);
        // Every weight away from its start, so that every branch carries a gradient.
        for tensor in model.params.tensors_mut() {
            let shape = tensor.shape().to_vec();
            *tensor = random(&mut rng, &shape, 0.4);
        }
        let (batch, frames) = (2, 7 + rng.below(5));
        let noisy = random(&mut rng, &[batch, frames, channels], 2.0);
        let target = random(&mut rng, &[batch, frames, channels], 2.0);
        let real = vec![frames, 5 + rng.below(frames - 5)];
        let frozen = if model.config.levels.is_empty() {
            0
        } else {
            2 * model.config.linear_filters()
        };
        let loss = |model: &Denoiser<f64>, with_gradient: bool| {
            let inputs = model.inputs(&noisy, &real);
            let mut tape = Tape::new();
            let vars = model.record(&mut tape, true);
            let recorded = inputs.record(&mut tape);
            let y = tape.input(target.clone(), false);
            let out = model.forward(&mut tape, &vars, &recorded);
            let loss = tape.mse_over_frames(out, y, &real);
            let value = tape.value(loss).first().copied().expect("a scalar");
            let grads = with_gradient.then(|| {
                let mut g = tape.backward(loss);
                vars.iter()
                    .enumerate()
                    .map(|(i, &v)| match g.take(v) {
                        Some(grad) => grad,
                        None if i < frozen => ArrayD::zeros(model.params.tensors()[i].raw_dim()),
                        None => panic!("parameter {i} has no gradient"),
                    })
                    .collect::<Vec<_>>()
            });
            (value, grads)
        };
        let (_, grads) = loss(&model, true);
        let grads = grads.expect("asked for");
        const STEP: f64 = 1e-6;
        // The bank is frozen: training never moves it, and its answer is an input.
        for (index, grad) in grads.iter().enumerate().skip(frozen) {
            let (mut worst, mut scale) = (0.0f64, 1e-8f64);
            for flat in 0..grad.len() {
                let mut shifted = model.clone();
                shifted.params.tensors_mut()[index]
                    .as_slice_mut()
                    .expect("standard")[flat] += STEP;
                let (plus, _) = loss(&shifted, false);
                shifted.params.tensors_mut()[index]
                    .as_slice_mut()
                    .expect("standard")[flat] -= 2.0 * STEP;
                let (minus, _) = loss(&shifted, false);
                let numeric = (plus - minus) / (2.0 * STEP);
                let exact = grad.as_slice().expect("standard")[flat];
                worst = worst.max((numeric - exact).abs());
                scale = scale.max(numeric.abs()).max(exact.abs());
            }
            assert!(
                worst / scale < 1e-6,
                "seed {seed}, {}: relative error {:.2e}",
                model.params.names()[index],
                worst / scale
            );
        }
    }
}

#[test]
fn an_untrained_denoiser_returns_its_input_or_its_gaussian_smoothing() {
    let config = small();
    let channels = config.channels;
    let clip = smooth_windows(1, 50, channels, 4);
    let mut rng = Rng::new(9);
    let noisy = clip.mapv(|v| v + rng.normal() as f32);
    let model = Denoiser::<f32>::new(config, vec![1.0; channels], vec![3.0; channels], 1);
    assert_eq!(model.denoise(noisy.view()), noisy, "untrained, the input");

    let sigma = 1.3;
    let smoothing = model.starting_as_gaussian(sigma);
    let answer = smoothing.denoise(noisy.view());
    // Gaussian smoothing over the linear branch's taps, the first and last frames repeated.
    let half = (small().linear_kernel / 2) as isize;
    let taps: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let total: f64 = taps.iter().sum();
    let last = noisy.nrows() as isize - 1;
    for t in 0..noisy.nrows() {
        for c in 0..channels {
            let expected: f64 = (-half..=half)
                .zip(&taps)
                .map(|(k, w)| {
                    w * f64::from(noisy[[(t as isize + k).clamp(0, last) as usize, c]]) / total
                })
                .sum();
            assert!(
                (f64::from(answer[[t, c]]) - expected).abs() < 1e-4,
                "frame {t}, channel {c}: {} against {expected}",
                answer[[t, c]]
            );
        }
    }
}

#[test]
fn training_cleans_noisy_smooth_signals_better_than_its_gaussian_start() {
    let config = DenoiserConfig {
        channels: 6,
        linear_kernel: 21,
        layers: 2,
        width: 16,
        kernel: 5,
        noise_input: true,
        levels: vec![],
        detrend: false,
    };
    let frames = 60;
    let clean = smooth_windows(48, frames, config.channels, 1);
    let mean = clean.mean_axis(ndarray::Axis(0)).expect("rows").to_vec();
    let std = clean.std_axis(ndarray::Axis(0), 0.0).to_vec();
    let model = Denoiser::new(config.clone(), mean, std, 2).starting_as_gaussian(1.0);
    let start = model.clone();
    let mut run = DenoiserTraining::new(
        model,
        AdamConfig {
            learning_rate: 1e-3,
            ..AdamConfig::default()
        },
        2.0,
        3,
    );
    let windows = clean
        .clone()
        .into_shape_with_order((48, frames, config.channels))
        .expect("whole windows");
    for step in 0..600 {
        let pick: Vec<usize> = (0..8).map(|i| (step * 8 + i) % 48).collect();
        let batch = windows.select(ndarray::Axis(0), &pick).into_dyn();
        let loss = run.step(batch, &[frames; 8]);
        assert!(loss.is_finite(), "step {step}: loss {loss}");
    }
    // Held-out signals at 1 cm of noise (per three channels, as for a joint).
    let test = smooth_windows(8, frames, config.channels, 77);
    let mut rng = Rng::new(5);
    let sigma = 1.0 / 3f64.sqrt();
    let noisy = test.mapv(|v| v + (sigma * rng.normal()) as f32);
    let (mut before, mut after, mut raw) = (0.0, 0.0, 0.0);
    for w in 0..8 {
        let rows = ndarray::Slice::from(w * frames..(w + 1) * frames);
        let (n, c) = (
            noisy.slice_axis(ndarray::Axis(0), rows),
            test.slice_axis(ndarray::Axis(0), rows),
        );
        raw += mean_joint_distance(n, c);
        before += mean_joint_distance(start.denoise(n).view(), c);
        after += mean_joint_distance(run.model.denoise(n).view(), c);
    }
    assert!(
        before < 0.8 * raw,
        "the smoothing cleans: {before} against {raw}"
    );
    assert!(
        after < 0.92 * before,
        "training cleans better than its start: {after} against {before} (noisy {raw})"
    );
}

#[test]
fn a_saved_denoiser_loads_to_the_same_answers_and_other_files_are_refused() {
    let folder = std::env::temp_dir().join(format!("denoiser-test-{}", std::process::id()));
    std::fs::create_dir_all(&folder).expect("temp folder");
    let config = small();
    let channels = config.channels;
    let mut model = Denoiser::<f32>::new(config, vec![0.5; channels], vec![2.0; channels], 3)
        .starting_as_gaussian(1.0);
    let mut rng = Rng::new(3);
    for tensor in model.params.tensors_mut() {
        tensor.mapv_inplace(|v| v + 0.1 * rng.normal() as f32);
    }
    let path = folder.join("d.safetensors");
    model.save(&path, "{\"note\": 1}").expect("saved");
    let (loaded, training) = Denoiser::load(&path).expect("loaded");
    assert_eq!(training, "{\"note\": 1}");
    assert_eq!(loaded, model);
    let clip = smooth_windows(1, 30, channels, 8);
    assert_eq!(loaded.denoise(clip.view()), model.denoise(clip.view()));

    // A network checkpoint is not a denoiser, and says so.
    let network = folder.join("model.safetensors");
    let config = ModelConfig {
        frames: 8,
        channels: 3,
        ratios: 5,
        widths: [2, 2, 2],
        kernel: 3,
    };
    Checkpoint {
        model: Model::new(config, 0),
        stats: None,
        training: None,
    }
    .save(&network)
    .expect("saved");
    let error = Denoiser::load(&network).expect_err("refused").to_string();
    assert!(error.contains("not a denoiser"), "{error}");
    std::fs::remove_dir_all(&folder).ok();
}

/// Windows whose channels move together, as the joints of one body do: each channel the same
/// gains (one body, whatever the seed) times two motions shared by the window, plus a small
/// motion of its own.
fn shared_windows(count: usize, frames: usize, channels: usize, seed: u64) -> Array2<f32> {
    let shared = smooth_windows(count, frames, 2, seed);
    let own = smooth_windows(count, frames, channels, seed ^ 0xF00D);
    let mut rng = Rng::new(0xB0D1);
    let gains: Vec<[f32; 2]> = (0..channels)
        .map(|_| {
            [
                rng.uniform_in(-1.5, 1.5) as f32,
                rng.uniform_in(-1.5, 1.5) as f32,
            ]
        })
        .collect();
    Array2::from_shape_fn((count * frames, channels), |(r, c)| {
        gains[c][0] * shared[[r, 0]] + gains[c][1] * shared[[r, 1]] + 0.1 * own[[r, c]]
    })
}

/// The filters' fitting set: 40 windows of 120 frames of [`shared_windows`], with their
/// means and deviations per channel.
fn fitting_set(channels: usize) -> (Array2<f32>, Vec<f32>, Vec<f32>) {
    let clean = shared_windows(40, 120, channels, 11);
    let mean = clean.mean_axis(ndarray::Axis(0)).expect("rows").to_vec();
    let std = clean.std_axis(ndarray::Axis(0), 0.0).to_vec();
    (clean, mean, std)
}

/// `clean`'s windows of `frames` rows, each whole, as `fit_linear_branch` takes them.
fn windows_of(clean: &Array2<f32>, frames: usize) -> Vec<(ndarray::ArrayView2<'_, f32>, usize)> {
    (0..clean.nrows() / frames)
        .map(|w| {
            let rows = ndarray::Slice::from(w * frames..(w + 1) * frames);
            (clean.slice_axis(ndarray::Axis(0), rows), frames)
        })
        .collect()
}

#[test]
fn the_least_squares_start_cleans_better_than_a_gaussian_and_keeps_clean_motion() {
    let config = DenoiserConfig {
        channels: 6,
        linear_kernel: 15,
        layers: 2,
        width: 4,
        kernel: 3,
        noise_input: false,
        levels: vec![],
        detrend: false,
    };
    let frames = 120;
    let (clean, mean, std) = fitting_set(config.channels);
    let windows = windows_of(&clean, frames);
    let gaussian =
        Denoiser::new(config.clone(), mean.clone(), std.clone(), 2).starting_as_gaussian(1.874);
    let mut fitted = Denoiser::new(config.clone(), mean, std, 2);
    let sigma = 1.0 / 3f64.sqrt();
    fitted
        .fit_linear_branch(&windows, sigma * sigma, 1)
        .expect("fitted");
    let test = shared_windows(8, frames, config.channels, 78);
    let mut rng = Rng::new(6);
    let noisy = test.mapv(|v| v + (sigma * rng.normal()) as f32);
    let (mut raw, mut smooth, mut fit, mut blur) = (0.0, 0.0, 0.0, 0.0);
    for w in 0..8 {
        let rows = ndarray::Slice::from(w * frames..(w + 1) * frames);
        let (n, c) = (
            noisy.slice_axis(ndarray::Axis(0), rows),
            test.slice_axis(ndarray::Axis(0), rows),
        );
        raw += mean_joint_distance(n, c) / 8.0;
        smooth += mean_joint_distance(gaussian.denoise(n).view(), c) / 8.0;
        fit += mean_joint_distance(fitted.denoise(n).view(), c) / 8.0;
        blur += mean_joint_distance(fitted.denoise(c).view(), c) / 8.0;
    }
    eprintln!("noisy {raw}, gaussian {smooth}, fitted {fit}, clean through the fit {blur}");
    assert!(
        fit < 0.8 * smooth,
        "the fit cleans better: {fit} against {smooth} (noisy {raw})"
    );
    assert!(
        blur < 0.5 * fit,
        "clean motion comes through: {blur} against {fit}"
    );
}

#[test]
fn the_noise_estimate_reads_white_noise_and_not_smooth_motion() {
    let clean = smooth_windows(1, 240, 12, 21);
    assert!(
        noise_estimate(clean.view()) < 0.01,
        "{}",
        noise_estimate(clean.view())
    );
    for sigma in [0.1, 0.5, 1.0] {
        let mut rng = Rng::new(4);
        let noisy = clean.mapv(|v| v + (sigma * rng.normal()) as f32);
        let estimate = noise_estimate(noisy.view());
        assert!(
            (estimate - sigma).abs() < 0.05 * sigma,
            "{estimate} for {sigma}"
        );
    }
    let short = noise_estimate(clean.slice_axis(ndarray::Axis(0), ndarray::Slice::from(..4)));
    assert!(short.abs() < 1e-300, "four frames read {short}");
}

/// Six channels, 15-tap linear filters (a bank of `levels`, or one where it is empty), no
/// deep branch.
fn linear_only(levels: Vec<f64>) -> DenoiserConfig {
    DenoiserConfig {
        channels: 6,
        linear_kernel: 15,
        layers: 0,
        width: 0,
        kernel: 3,
        noise_input: false,
        levels,
        detrend: false,
    }
}

/// Each denoiser's mean distance from `clean` of its answers on `noisy`, window by window of
/// `frames` rows.
fn mean_distances<const N: usize>(
    denoisers: [&Denoiser<f32>; N],
    noisy: &Array2<f32>,
    clean: &Array2<f32>,
    frames: usize,
) -> [f64; N] {
    let windows = clean.nrows() / frames;
    denoisers.map(|denoiser| {
        (0..windows)
            .map(|w| {
                let rows = ndarray::Slice::from(w * frames..(w + 1) * frames);
                let (n, c) = (
                    noisy.slice_axis(ndarray::Axis(0), rows),
                    clean.slice_axis(ndarray::Axis(0), rows),
                );
                mean_joint_distance(denoiser.denoise(n).view(), c)
            })
            .sum::<f64>()
            / windows as f64
    })
}

/// The mean over `draws` noise draws of `ratio(draw)` (one denoiser's distance to the clean
/// motion over another's), and its standard error: a bound on a ratio is checked on the mean
/// and three standard errors, not on one draw's luck.
fn mean_ratio(draws: u64, ratio: impl Fn(u64) -> f64) -> (f64, f64) {
    let ratios: Vec<f64> = (0..draws).map(ratio).collect();
    let n = draws as f64;
    let mean = ratios.iter().sum::<f64>() / n;
    let spread = (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (mean, spread / n.sqrt())
}

#[test]
fn a_bank_of_filters_leaves_clean_motion_and_cleans_every_noise_level_as_one_filter_at_best() {
    let config = linear_only(vec![]);
    let frames = 120;
    let (clean, mean, std) = fitting_set(config.channels);
    let windows = windows_of(&clean, frames);
    // One filter for levels even in 0..2 cm per joint (the mean variance 4/9 per channel),
    // against a bank of filters each solved at its level.
    let mut one = Denoiser::new(config.clone(), mean.clone(), std.clone(), 2);
    one.fit_linear_branch(&windows, 4.0 / 9.0, 1)
        .expect("fitted");
    let banked = DenoiserConfig {
        levels: vec![0.01, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0],
        ..config
    };
    let mut bank = Denoiser::new(banked, mean, std, 2);
    bank.fit_linear_branch(&windows, f64::NAN, 1)
        .expect("fitted");
    let frames = 480;
    let test = shared_windows(8, frames, 6, 78);
    // Windows of 8 s, as clips are: the bank's risk estimate reads the noise's covariance
    // from the window, which 2 s of 6 channels give too loosely. Measured: clean 0.00001
    // against 0.068 cm, 0.1 cm of noise 0.063 against 0.085, 0.3 cm 0.163 against 0.166,
    // 0.6 cm (the one filter's own level is 0.67) 0.3083 against 0.3082.
    // Over 8 noise draws, the bank's distance over the one filter's, its mean and three
    // standard errors under the bound. Measured: 0.741 (standard error 0.003) at 0.1 cm,
    // 0.987 (0.001) at 0.3 cm, 1.003 (0.0006) at 0.6 cm.
    for (sigma, most) in [(0.0, 0.3), (0.1, 0.85), (0.3, 1.0), (0.6, 1.01)] {
        let (ratio, standard_error) = mean_ratio(if sigma > 0.0 { 8 } else { 2 }, |draw| {
            let mut rng = Rng::new(6 + draw);
            let noisy = test.mapv(|v| v + (sigma * rng.normal()) as f32);
            let [with_one, with_bank] = mean_distances([&one, &bank], &noisy, &test, frames);
            with_bank / with_one
        });
        eprintln!(
            "noise {sigma}: the bank {ratio} of one filter (standard error {standard_error})"
        );
        assert!(
            ratio + 3.0 * standard_error < most,
            "noise {sigma}: the bank {ratio} (standard error {standard_error}) of one filter"
        );
    }
}

/// `shared_windows` played `speed` times as fast: each window's frames of a `speed` times
/// longer one, every `speed`-th.
fn fast_windows(
    count: usize,
    frames: usize,
    channels: usize,
    seed: u64,
    speed: usize,
) -> Array2<f32> {
    let slow = shared_windows(count, frames * speed, channels, seed);
    Array2::from_shape_fn((count * frames, channels), |(r, c)| {
        let (w, t) = (r / frames, r % frames);
        slow[[w * frames * speed + t * speed, c]]
    })
}

/// A mixing of 6 channels' noise (per frame, independent over time): channel c draws on
/// channels up to c, so the noise is correlated across channels and unequal on them, as on a
/// clip normalized onto the reference body. Its covariance is `mixing * mixing^T`.
fn mixing(sigma: f64, channels: usize) -> Array2<f64> {
    let mut rng = Rng::new(0x5EED);
    Array2::from_shape_fn((channels, channels), |(r, c)| {
        if c <= r {
            sigma * rng.uniform_in(0.2, 1.0)
        } else {
            0.0
        }
    })
}

fn with_noise(clean: &Array2<f32>, mixing: &Array2<f64>, seed: u64) -> Array2<f32> {
    let mut rng = Rng::new(seed);
    let mut noisy = clean.clone();
    for mut row in noisy.rows_mut() {
        let z: Vec<f64> = (0..mixing.ncols()).map(|_| rng.normal()).collect();
        for (c, v) in row.iter_mut().enumerate() {
            *v += (0..mixing.ncols())
                .map(|k| mixing[[c, k]] * z[k])
                .sum::<f64>() as f32;
        }
    }
    noisy
}

#[test]
fn the_noise_covariance_is_read_from_a_noisy_clip_and_not_from_its_motion_or_a_glitch() {
    let clean = shared_windows(1, 3000, 6, 5);
    let m = mixing(0.5, 6);
    let truth = m.dot(&m.t());
    let mut noisy = with_noise(&clean, &m, 9);
    // A glitch: one frame's joints thrown 50 cm, as a joint flipping in the capture.
    noisy.row_mut(1500).mapv_inplace(|v| v + 50.0);
    let estimate = noise_covariance(noisy.view());
    let norm = |a: &Array2<f64>| a.iter().map(|v| v * v).sum::<f64>().sqrt();
    let error = norm(&(&estimate - &truth)) / norm(&truth);
    assert!(error < 0.1, "{error}: {estimate:?} against {truth:?}");
    let still = noise_covariance(clean.view());
    let ratio = still.diag().sum() / truth.diag().sum();
    assert!(ratio < 1e-3, "the motion alone reads {ratio} of the noise");
    let short = noise_covariance(clean.slice_axis(ndarray::Axis(0), ndarray::Slice::from(..4)));
    assert!(
        short.iter().all(|v| v.abs() < 1e-300),
        "four frames read {short:?}"
    );
}

/// A bank of 7 levels solved on [`fitting_set`] (motion of 0.2 to 1.5 Hz).
fn fitted_bank() -> Denoiser<f32> {
    let config = linear_only(vec![0.01, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0]);
    let (clean, mean, std) = fitting_set(config.channels);
    let mut bank = Denoiser::new(config, mean, std, 2);
    bank.fit_linear_branch(&windows_of(&clean, 120), f64::NAN, 1)
        .expect("fitted");
    bank
}

/// Filter `filter` of `bank` alone, a denoiser of one filter: its answer less its input is
/// what that filter adds.
fn one_filter_of(bank: &Denoiser<f32>, filter: usize) -> Denoiser<f32> {
    let config = DenoiserConfig {
        levels: vec![],
        ..bank.config.clone()
    };
    let tensors = bank.params.tensors()[2 * filter..2 * filter + 2].to_vec();
    let params = Parameters::new(vec!["linear.weight".into(), "linear.bias".into()], tensors);
    Denoiser::from_params(config, params, bank.mean.clone(), bank.std.clone()).expect("one filter")
}

/// E[n_a(s) n_b(t)] for noise of covariances `lags` (`lags[l][a][b]` = E[n_a(t + l)
/// n_b(t)], zero beyond the last).
fn together(lags: &[Array2<f64>], a: usize, s: usize, b: usize, t: usize) -> f64 {
    let lag = s.abs_diff(t);
    match lags.get(lag) {
        Some(c) if s >= t => c[[a, b]],
        Some(c) => c[[b, a]],
        None => 0.0,
    }
}

/// `noise_penalty` against its definition, for the noise of covariances `lags`: the answer
/// is linear, so a unit step on one value moves it by that column of the derivative exactly,
/// and the penalty sums each value's derivative times its covariance with the noise.
fn check_penalty_against_derivatives(lags: &[Array2<f64>]) {
    let bank = fitted_bank();
    let frames = 40;
    let clean = fast_windows(1, frames, 6, 8, 2);
    for filter in [0, 3, 6] {
        let one = one_filter_of(&bank, filter);
        let added = |x: &Array2<f32>| {
            let x64 = x.mapv(f64::from);
            one.cast::<f64>().denoise(x64.view()) - &x64
        };
        let base = added(&clean);
        let mut by_frame = vec![0.0; frames];
        for s in 0..frames {
            for from in 0..6 {
                let mut moved = clean.clone();
                moved[[s, from]] += 1.0;
                let column = added(&moved) - &base;
                for (t, sum) in by_frame.iter_mut().enumerate() {
                    for c in 0..6 {
                        *sum += together(lags, from, s, c, t) * column[[t, c]];
                    }
                }
            }
        }
        for stretch in [0..frames, 0..10, 3..9, 10..30, 30..frames, 33..38] {
            let expected: f64 = by_frame[stretch.clone()].iter().sum();
            let penalty = bank.noise_penalty(filter, lags, stretch.clone(), frames);
            assert!(
                (penalty - expected).abs() < 1e-6 * expected.abs().max(1.0),
                "filter {filter}, frames {stretch:?}, {} lags: {penalty} against {expected}",
                lags.len()
            );
        }
    }
}

#[test]
fn a_filters_noise_penalty_is_the_noise_times_the_derivative_of_its_answer() {
    let m = mixing(0.4, 6);
    check_penalty_against_derivatives(&[m.dot(&m.t())]);
}

#[test]
fn a_filters_noise_penalty_holds_for_noise_correlated_over_frames() {
    // Covariances at lags 0 to 4, not symmetric beyond lag 0, and the last beyond the
    // half kernel of 7 (which the filter never reaches).
    let m = mixing(0.4, 6);
    let mut rng = Rng::new(77);
    let mut lags = vec![m.dot(&m.t())];
    for l in 1..=8 {
        let a = Array2::from_shape_fn((6, 6), |_| rng.uniform_in(-1.0, 1.0) / l as f64);
        lags.push(m.dot(&a).dot(&m.t()));
    }
    check_penalty_against_derivatives(&lags);
}

/// Stein's identity over `draws` noisy copies of `clean` (`noisy(draw)`): the mean over the
/// draws of how far `one`'s risk estimate (its answer's change squared, plus twice
/// `penalty`, plus the noise's total) misses its squared error, and the miss's standard
/// error. Asserts that the draws are enough to tell (a standard error under 2 % of the
/// error) and that the mean miss lies within three standard errors of zero.
fn stein_misses(
    what: &str,
    one: &Denoiser<f32>,
    clean: &Array2<f32>,
    penalty: f64,
    noise_total: f64,
    draws: u64,
    noisy: impl Fn(u64) -> Array2<f32>,
) -> (f64, f64) {
    let (misses, errors): (Vec<f64>, Vec<f64>) = (0..draws)
        .map(|draw| {
            let noisy = noisy(draw);
            let out = one.denoise(noisy.view());
            let added: f64 = (&out - &noisy).iter().map(|&v| f64::from(v).powi(2)).sum();
            let error: f64 = (&out - clean).iter().map(|&v| f64::from(v).powi(2)).sum();
            (added + 2.0 * penalty + noise_total - error, error)
        })
        .unzip();
    let n = draws as f64;
    let miss = misses.iter().sum::<f64>() / n;
    let error = errors.iter().sum::<f64>() / n;
    let spread = (misses.iter().map(|m| (m - miss).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let standard_error = spread / n.sqrt();
    eprintln!(
        "{what}: error {error}, mean miss {miss} (standard error {standard_error}; noise {noise_total})"
    );
    assert!(
        standard_error < 0.02 * error,
        "{what}: too few draws to tell: {standard_error} of {error}"
    );
    assert!(
        miss.abs() < 3.0 * standard_error,
        "{what}: the estimate misses by {miss} on average (standard error {standard_error})"
    );
    (miss, standard_error)
}

#[test]
fn a_filters_risk_estimate_is_on_average_the_squared_error_of_its_answer() {
    // Stein's identity, the ground of the bank's choice: |g|^2 + 2 penalty + the noise's
    // total is the expected squared error of the noisy values plus g. Each draw's estimate
    // misses its error by a zero-mean amount; the mean miss over the draws must lie within
    // three of its standard errors of zero, and those must be small beside the error.
    let bank = fitted_bank();
    let frames = 960;
    let m = mixing(0.4, 6);
    let covariance = m.dot(&m.t());
    let noise_total = frames as f64 * covariance.diag().sum();
    for (speed, filter) in [(1, 4), (3, 2), (3, 6)] {
        let clean = fast_windows(1, frames, 6, 31, speed);
        let one = one_filter_of(&bank, filter);
        let penalty =
            bank.noise_penalty(filter, std::slice::from_ref(&covariance), 0..frames, frames);
        let what = format!("speed {speed}, filter {filter}");
        stein_misses(&what, &one, &clean, penalty, noise_total, 400, |draw| {
            with_noise(&clean, &m, 100 + draw)
        });
    }
}

/// A low-pass FIR at `cutoff` cycles a frame: a Hann-windowed sinc of `taps` (odd), its
/// gain 1 at 0 Hz.
fn low_pass_taps(cutoff: f64, taps: usize) -> Vec<f64> {
    let half = (taps / 2) as f64;
    let raw: Vec<f64> = (0..taps)
        .map(|k| {
            let x = k as f64 - half;
            let sinc = if x == 0.0 {
                2.0 * cutoff
            } else {
                (std::f64::consts::TAU * cutoff * x).sin() / (std::f64::consts::PI * x)
            };
            let hann = 0.5 + 0.5 * (std::f64::consts::PI * x / (half + 1.0)).cos();
            sinc * hann
        })
        .collect();
    let sum: f64 = raw.iter().sum();
    raw.into_iter().map(|h| h / sum).collect()
}

/// Noise mixed across channels by `mixing` and smoothed over time by `taps`, scaled so that
/// its covariance at lag 0 is `mixing * mixing^T`; with its covariances at lags 0 to
/// `max_lag`.
fn with_coloured_noise(
    clean: &Array2<f32>,
    mixing: &Array2<f64>,
    taps: &[f64],
    seed: u64,
    max_lag: usize,
) -> (Array2<f32>, Vec<Array2<f64>>) {
    let (frames, channels) = clean.dim();
    let norm = taps.iter().map(|h| h * h).sum::<f64>().sqrt();
    let mut rng = Rng::new(seed);
    let white = Array2::from_shape_fn((frames + taps.len(), channels), |_| rng.normal());
    let mut noisy = clean.clone();
    for t in 0..frames {
        let z: Vec<f64> = (0..channels)
            .map(|k| {
                taps.iter()
                    .enumerate()
                    .map(|(m, h)| h * white[[t + m, k]])
                    .sum::<f64>()
                    / norm
            })
            .collect();
        for c in 0..channels {
            noisy[[t, c]] += (0..channels).map(|k| mixing[[c, k]] * z[k]).sum::<f64>() as f32;
        }
    }
    let covariance = mixing.dot(&mixing.t());
    let lags = (0..=max_lag)
        .map(|l| {
            let r: f64 = (0..taps.len().saturating_sub(l))
                .map(|m| taps[m] * taps[m + l])
                .sum();
            &covariance * (r / (norm * norm))
        })
        .collect();
    (noisy, lags)
}

#[test]
fn a_filters_risk_estimate_holds_for_noise_correlated_over_frames() {
    // Stein's identity as above, for noise smoothed at 15 Hz before it is added (capture
    // filtered on the way), with the penalty of its covariances over lags.
    let bank = fitted_bank();
    let frames = 960;
    let m = mixing(0.4, 6);
    let taps = low_pass_taps(0.25, 21);
    let (_, lags) = with_coloured_noise(&Array2::zeros((1, 6)), &m, &taps, 0, 7);
    let noise_total = frames as f64 * lags[0].diag().sum();
    for (speed, filter) in [(1, 4), (3, 6)] {
        let clean = fast_windows(1, frames, 6, 31, speed);
        let one = one_filter_of(&bank, filter);
        let penalty = bank.noise_penalty(filter, &lags, 0..frames, frames);
        let white_penalty = bank.noise_penalty(filter, &lags[..1], 0..frames, frames);
        let what = format!("smoothed noise, speed {speed}, filter {filter}");
        let (miss, standard_error) =
            stein_misses(&what, &one, &clean, penalty, noise_total, 400, |draw| {
                with_coloured_noise(&clean, &m, &taps, 500 + draw, 0).0
            });
        // Taken for white, the same noise's estimate misses by twice the difference of the
        // penalties: what the bank's choice got wrong before the lags were read.
        let white_miss = miss + 2.0 * (white_penalty - penalty);
        eprintln!("{what}: taken for white, the estimate misses by {white_miss}");
        assert!(
            white_miss.abs() > 10.0 * standard_error,
            "{what}: as white it missed by {white_miss} only"
        );
    }
}

/// A mixing of `points` points' noise (x, y, z each): each point's own random 3 x 3 of the
/// same size, as world noise on every joint is, put in its facing.
fn per_point_mixing(sigma: f64, points: usize) -> Array2<f64> {
    let mut rng = Rng::new(0xFACE);
    let mut out = Array2::zeros((3 * points, 3 * points));
    for p in 0..points {
        for r in 0..3 {
            for c in 0..=r {
                out[[3 * p + r, 3 * p + c]] = sigma * rng.uniform_in(0.3, 1.0);
            }
        }
    }
    out
}

#[test]
fn noise_smoothed_over_time_is_read_at_every_lag_and_white_noise_at_lag_0_alone() {
    let (points, channels) = (9, 27);
    let clean = shared_windows(1, 3600, channels, 5);
    let m = per_point_mixing(0.5, points);
    let trace = |c: &Array2<f64>| c.diag().sum();
    // Smoothed at 15 Hz (0.25 cycles a frame): flat below, none of it above 18.
    let taps = low_pass_taps(0.25, 41);
    let (noisy, truth) = with_coloured_noise(&clean, &m, &taps, 3, 8);
    let estimate = noise_lag_covariances(noisy.view(), 8);
    assert_eq!(estimate.len(), 9);
    let total = trace(&truth[0]);
    for (l, (e, t)) in estimate.iter().zip(&truth).enumerate() {
        eprintln!("lag {l}: {} against {}", trace(e), trace(t));
        assert!(
            (trace(e) - trace(t)).abs() < 0.1 * total,
            "lag {l}: {} against {} (of {total})",
            trace(e),
            trace(t)
        );
    }
    let norm = |a: &Array2<f64>| a.iter().map(|v| v * v).sum::<f64>().sqrt();
    let spread_error = norm(&(&estimate[0] - &truth[0])) / norm(&truth[0]);
    assert!(spread_error < 0.2, "across channels {spread_error} off");
    // White: the fourth differences' floor at lag 0, next to nothing beyond.
    let white_noisy = with_noise(&clean, &m, 9);
    let white = noise_lag_covariances(white_noisy.view(), 8);
    let floor = trace(&white[0]);
    assert!(
        (floor / total - 1.0).abs() < 0.1,
        "white floor {floor} of {total}"
    );
    for (l, c) in white.iter().enumerate().skip(1) {
        assert!(
            trace(c).abs() < 0.03 * floor,
            "white noise at lag {l}: {}",
            trace(c)
        );
    }
    // The motion alone (under 2 Hz) reads nothing, nor does one point buzzing at 10 Hz (a
    // foot striking); a clip shorter than a stretch gets its white floor alone.
    let still = noise_lag_covariances(clean.view(), 8);
    assert!(
        still.iter().all(|c| trace(c).abs() < 1e-3 * total),
        "motion read as noise"
    );
    let mut buzzing = clean.clone();
    for t in 0..buzzing.nrows() {
        let buzz = (std::f64::consts::TAU * 10.0 * t as f64 / 60.0).sin();
        for c in 0..3 {
            buzzing[[t, c]] += (2.0 * buzz) as f32;
        }
    }
    // (Its fourth differences read it as white noise of 0.17 cm on its three channels, as
    // they always did; nothing more is added.)
    let buzz = noise_lag_covariances(buzzing.view(), 8);
    let buzz_floor = noise_covariance(buzzing.view());
    assert!(
        (trace(&buzz[0]) - trace(&buzz_floor)).abs() < 1e-3 * total,
        "a buzzing point read as noise: {} over its floor {}",
        trace(&buzz[0]),
        trace(&buzz_floor)
    );
    assert!(
        buzz[1..].iter().all(|c| trace(c).abs() < 1e-3 * total),
        "a buzzing point read as noise over frames"
    );
    let short = clean.slice_axis(ndarray::Axis(0), ndarray::Slice::from(..100));
    let short = noise_lag_covariances(short, 8);
    assert!(short[1..].iter().all(|c| c.iter().all(|&v| v == 0.0)));
}

#[test]
fn the_chosen_blend_has_the_least_risk_estimate_of_any_blend() {
    let levels = [0.1, 0.3, 0.6, 1.0];
    let mut rng = Rng::new(12);
    for _ in 0..50 {
        // Inner products of four random answers over a stretch, and random penalties.
        let answers = Array2::from_shape_fn((4, 30), |_| rng.normal());
        let products = answers.dot(&answers.t());
        let penalties: Vec<f64> = (0..4).map(|_| rng.uniform_in(-20.0, 5.0)).collect();
        let chosen = BankBlend::choose(&levels, products.view(), &penalties);
        let risk = |lower: Option<usize>, upper: usize, a: f64| {
            let mut g = answers.row(upper).mapv(|v| a * v);
            let mut penalty = a * penalties[upper];
            if let Some(l) = lower {
                g = g + answers.row(l).mapv(|v| (1.0 - a) * v);
                penalty += (1.0 - a) * penalties[l];
            }
            g.dot(&g) + 2.0 * penalty
        };
        let recomputed = risk(chosen.lower, chosen.upper, chosen.share);
        assert!((recomputed - chosen.risk).abs() < 1e-9 * recomputed.abs().max(1.0));
        let from = chosen.lower.map_or(0.0, |l| levels[l]);
        assert!(
            (chosen.level - (from + chosen.share * (levels[chosen.upper] - from))).abs() < 1e-12
        );
        for (lower, upper) in [(None, 0), (Some(0), 1), (Some(1), 2), (Some(2), 3)] {
            for step in 0..=100 {
                let other = risk(lower, upper, step as f64 / 100.0);
                assert!(
                    chosen.risk <= other + 1e-9,
                    "{chosen:?} against {other} at {lower:?}-{upper}"
                );
            }
        }
    }
}

#[test]
fn a_bank_smooths_as_a_clips_own_motion_asks_not_as_its_fitting_set_did() {
    let bank = fitted_bank();
    // The filter solved at the noise's level on the same set, one for every clip: what a
    // bank choosing by the clip's estimated noise alone would take.
    let (clean_set, mean, std) = fitting_set(6);
    let mut at_level = Denoiser::new(
        DenoiserConfig {
            levels: vec![],
            ..bank.config.clone()
        },
        mean,
        std,
        2,
    );
    let sigma = 0.4;
    at_level
        .fit_linear_branch(&windows_of(&clean_set, 120), sigma * sigma, 1)
        .expect("fitted");
    let frames = 480;
    let white = Array2::from_diag(&ndarray::Array1::from_elem(6, sigma));
    // Measured: like the fitting set 0.2062 (the bank) against 0.2056 (its level's filter:
    // the risk estimate's own noise costs a little where the level's filter is the best);
    // three times as fast 0.368 against 1.138; clean and fast, 0.0008 against 1.112.
    for (speed, noise, most) in [(1, true, 1.02), (3, true, 0.5), (3, false, 0.01)] {
        let clean = fast_windows(6, frames, 6, 47, speed);
        let noisy = if noise {
            with_noise(&clean, &white, 3)
        } else {
            clean.clone()
        };
        let [banked, fixed] = mean_distances([&bank, &at_level], &noisy, &clean, frames);
        eprintln!("speed {speed}, noise {noise}: the bank {banked}, the level's filter {fixed}");
        assert!(
            banked < most * fixed,
            "speed {speed}, noise {noise}: the bank {banked} against {fixed}"
        );
    }
}
