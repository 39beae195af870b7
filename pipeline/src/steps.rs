//! The steps between the network's features and the fitted body: a pose put on another
//! motion's path or posture, the decoder's buzz low-passed, features placed in the world, and
//! the feet the steps hold.

use mocap_dataset::filter::low_pass_signal;
use mocap_skeleton::nalgebra::{Rotation3, Vector3};
use mocap_skeleton::{
    FeatureFrame, JOINT_COUNT, Positions, VELOCITY_X, VELOCITY_Z, YAW_VELOCITY, joint,
    positions_from_features, trajectory,
};

/// `frames` with the root's velocity and turning of `path` (frame by frame; frames past its
/// end keep their own), and every joint moved by the difference, low-passed at `path_hz`, between `path`'s Hips and theirs, across the floor and, by
/// [`RISE_WITH_HIPS`], up and down: the pose of one motion on the path of another, the Hips
/// following the other's but for its fastest wavering. Where the source carries no more
/// noise than clean capture does, the difference across the floor is taken whole, fastest
/// part too: the Hips then travel exactly the path's.
///
/// The reference point's path alone left the network's Hips wavering about it: on 30 Bandai
/// validation clips (never trained on; arms 0.8 / legs 1.3) the output's root velocity was
/// 0.064 cm a frame off the source's. With the Hips moved onto the baseline's outright and
/// weighted 10 in the fit, 0.0065, but then the baseline's Hips brought a
/// noisy source's noise with them (1 cm of jitter: 2.6 cm a frame off, jerk nine times the
/// network's). With the difference low-passed: 0.039 on the clean clips; with jitter 0.33
/// against 0.175 before (the filtered baseline's: 0.34), at 3 to 5% more jerk. Moved across
/// the floor alone, the joints stood as far from the baseline's as before (5.94 cm; with
/// jitter 6.08 cm from the clean baseline's, 6.03 before); the rise ([`RISE_WITH_HIPS`])
/// brought them nearer.
///
/// `fast_share` (0 to 1) is how much of the difference's fastest part is taken: the source's
/// cleanness ([`crate::SourceNoise::clean_share`]), 1 for a clean capture.
pub(crate) fn with_path_of(
    frames: &[FeatureFrame],
    path: &[FeatureFrame],
    fast_share: f64,
    path_hz: f64,
) -> Vec<FeatureFrame> {
    let hips = 3 * (1 + joint::HIPS);
    let shared = frames.len().min(path.len());
    // The Hips' move per frame, x, y and z in the reference point's facing frame: the
    // difference's slow part, and across the floor its fast part by `fast_share`.
    let [dx, dy, dz] = [0, 1, 2].map(|axis| {
        let raw: Vec<f64> = (0..shared)
            .map(|t| path[t][hips + axis] - frames[t][hips + axis])
            .collect();
        let slow = low_pass_signal(&raw, path_hz, 60.0);
        let share = if axis == 1 { 0.0 } else { fast_share };
        raw.iter()
            .zip(slow)
            .map(|(r, s)| s + share * (r - s))
            .collect::<Vec<f64>>()
    });
    frames
        .iter()
        .enumerate()
        .map(|(t, frame)| {
            let mut out = *frame;
            if let Some(p) = path.get(t) {
                for k in [VELOCITY_X, VELOCITY_Z, YAW_VELOCITY] {
                    out[k] = p[k];
                }
                for point in 1..=JOINT_COUNT {
                    out[3 * point] += dx[t];
                    out[3 * point + 2] += dz[t];
                    out[3 * point + 1] += RISE_WITH_HIPS[point - 1] * dy[t];
                }
            }
            out
        })
        .collect()
}

/// The white noise (cm, [`white_noise_deviation`]) on the Hips of `frames` across the floor,
/// x and z pooled: what tells a noisy capture from a clean one ([`FAST_HIPS_NOISE_CM`]).
/// How much of the Hips' rise or fall [`with_path_of`] gives each canonical joint: all above
/// the legs, half at the knees, none at the feet, which stay where the network put them (the
/// planting holds them on the floor); the fit then bends the legs. On the 30 Bandai clips
/// there (arms 0.8 / legs 1.3) the distance to the baseline fell from 5.94 to 5.54 cm and
/// skating from 4.11 to 3.68 cm/s; on 24 held-out runs 13.1 -> 11.3 cm; on 13 CMU clips 19.6 ->
/// 16.5 cm, with skating 4.8 -> 5.3 (the baseline's 4.3). The knees wholly or not at all:
/// within 0.04 cm of that.
pub(crate) const RISE_WITH_HIPS: [f64; JOINT_COUNT] = {
    let mut share = [1.0; JOINT_COUNT];
    let mut side = 0;
    while side < 2 {
        let [_, knee, foot, toe] = joint::LEGS[side];
        share[knee] = 0.5;
        share[foot] = 0.0;
        share[toe] = 0.0;
        side += 1;
    }
    share
};
/// `low_passed` contacts (each foot point's flags, frame by frame), each run of contact grown
/// at either end through the frames where `raw` has that point in contact too: a step starts
/// and ends where the source's own contacts say, while the raw flags' flicker between steps
/// (capture noise) stays out. Where the low-passed flags started a step later or ended it
/// sooner than the raw ones, the feet had been free on frames the source has them down.
/// Measured on clips never trained on (arms 0.8 / legs 1.3, output skating in cm/s): 30 Bandai validation clips 3.93 -> 3.38 (the baseline 2.80), with 1 cm
/// of jitter 4.27 -> 4.01; 24 held-out runs 30.6 -> 21.2; 13 CMU clips 5.90 -> 5.39, with
/// jitter 6.83 -> 6.21; the distance to the baseline within 0.04 cm of before.
pub(crate) fn grown_contacts(low_passed: &[[bool; 4]], raw: &[[bool; 4]]) -> Vec<[bool; 4]> {
    let mut grown = low_passed.to_vec();
    let frames = low_passed.len().min(raw.len());
    for point in 0..4 {
        for t in 0..frames {
            if !low_passed[t][point] {
                continue;
            }
            // Back from a run's first frame, forward from its last, while raw agrees.
            if t == 0 || !low_passed[t - 1][point] {
                for u in (0..t).rev().take_while(|&u| raw[u][point]) {
                    grown[u][point] = true;
                }
            }
            if t + 1 == frames || !low_passed[t + 1][point] {
                for u in (t + 1..frames).take_while(|&u| raw[u][point]) {
                    grown[u][point] = true;
                }
            }
        }
    }
    grown
}

/// `frames` with every joint's coordinates (relative to the reference point) low-passed at
/// `cutoff_hz` ([`crate::OutputConfig::smooth_hz`]); the root's velocities as they were.
///
/// # Panics
/// When the cutoff is not under 30 Hz (half of 60 fps).
pub(crate) fn joints_low_passed(frames: &[FeatureFrame], cutoff_hz: f64) -> Vec<FeatureFrame> {
    let mut out = frames.to_vec();
    for c in 3..3 * (JOINT_COUNT + 1) {
        let signal: Vec<f64> = frames.iter().map(|f| f[c]).collect();
        let low = low_pass_signal(&signal, cutoff_hz, 60.0);
        for (frame, value) in out.iter_mut().zip(low) {
            frame[c] = value;
        }
    }
    out
}

/// `frames` with the slow part (under `cutoff_hz`) of every joint's place relative to the
/// reference point taken from `guide` (frame by frame; frames past its end keep their own):
/// the guide's posture, `frames`' motion about it. Each coordinate moves by the difference
/// between the two low-passed, so what `frames` carry above the cutoff stays theirs. The
/// root's velocities are left as they are ([`with_path_of`] gives the path).
///
/// Why: the network's answer stands furthest from the baseline's in its slowest part, a
/// posture it was not trained on. Measured with an hour's model on clips never trained on
/// (arms 0.8 / legs 1.3; the output's distance to the baseline, cm, with the
/// slow part under 0.5, 1, 2, 3, 6 Hz taken from the guide): 30 Bandai validation clips 2.41
/// with none of it, 1.40, 1.08, 0.73, 0.52, 0.27; 13 CMU clips 9.12, 4.01, 2.84, 1.63, 1.07,
/// 0.51.
///
/// # Panics
/// When the cutoff is not between 0 and 30 Hz (half of 60 fps).
pub(crate) fn with_posture_of(
    frames: &[FeatureFrame],
    guide: &[FeatureFrame],
    cutoff_hz: f64,
) -> Vec<FeatureFrame> {
    let shared = frames.len().min(guide.len());
    let mut out = frames.to_vec();
    for c in 3..3 * (JOINT_COUNT + 1) {
        let difference: Vec<f64> = (0..shared).map(|t| guide[t][c] - frames[t][c]).collect();
        let slow = low_pass_signal(&difference, cutoff_hz, 60.0);
        for (frame, shift) in out.iter_mut().zip(slow) {
            frame[c] += shift;
        }
    }
    out
}

/// Positions rebuilt from features start at the origin facing +Z; this puts them where the
/// baseline's motion starts, so that both can be compared and drawn together.
pub(crate) fn place(frames: &[FeatureFrame], start: &[Positions]) -> Vec<Positions> {
    let (positions, _) = positions_from_features(frames);
    let origin = trajectory(start);
    let (point, facing) = (origin.points[0], origin.facing[0]);
    let turn = Rotation3::from_axis_angle(&Vector3::y_axis(), facing);
    positions
        .iter()
        .map(|frame| frame.map(|p| turn * p + Vector3::new(point.x, 0.0, point.z)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_skeleton::{Body, FEATURE_COUNT, features};

    use crate::config::{NoiseRule, OutputConfig};

    use crate::noise::hips_noise;

    /// The reference body's T-pose walking a curve: turned by `turn + a` and placed at
    /// `at(a)` on frame `t`, with `a = 0.01 t`.
    fn walking_a_curve(
        frames: usize,
        turn: f64,
        at: impl Fn(f64) -> Vector3<f64>,
    ) -> Vec<Positions> {
        let pose = Body::reference().tpose();
        (0..frames)
            .map(|t| {
                let a = 0.01 * t as f64;
                let rotation = Rotation3::from_axis_angle(&Vector3::y_axis(), turn + a);
                pose.map(|p| rotation * p + at(a))
            })
            .collect()
    }

    #[test]
    fn a_pose_on_another_path_takes_its_hips_but_not_their_wavering() {
        // Two different motions: a T-pose walking a curve, and the same pose swaying, crouched
        // and stepping sideways on a straight line.
        let pose = Body::reference().tpose();
        let curve = walking_a_curve(240, 0.0, |a| Vector3::new(50.0 * a.sin(), 0.0, 80.0 * a));
        let sway: Vec<Positions> = (0..240)
            .map(|t| {
                let a = 0.05 * t as f64;
                let lean = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.1 * a.sin());
                pose.map(|p| lean * p + Vector3::new(3.0 * a.cos(), -2.0, 0.5 * t as f64))
            })
            .collect();
        let (pose_frames, path) = (features(&sway), features(&curve));
        let moved = with_path_of(
            &pose_frames,
            &path,
            1.0,
            OutputConfig::default().hips_path_hz,
        );
        let hips = 3 * (1 + joint::HIPS);
        for (t, ((m, p), own)) in moved.iter().zip(&path).zip(&pose_frames).enumerate() {
            for k in [VELOCITY_X, VELOCITY_Z, YAW_VELOCITY] {
                assert!((m[k] - p[k]).abs() < 1e-12, "frame {t} channel {k}");
            }
            // The path's Hips (their slow motion passes the filter; less closely within a few
            // frames of either end, where the reference point's smoothing runs out of frames
            // and the Hips move quickly about it), every joint's place across the floor
            // relative to the Hips, the upper body's height relative to them, and the feet's
            // own heights.
            let off = if (8..232).contains(&t) { 0.05 } else { 1.0 };
            for k in [hips, hips + 1, hips + 2] {
                assert!((m[k] - p[k]).abs() < off, "frame {t}: {} vs {}", m[k], p[k]);
            }
            for point in 1..=JOINT_COUNT {
                let relative = |f: &FeatureFrame, axis: usize| f[3 * point + axis] - f[hips + axis];
                for axis in [0, 2] {
                    assert!((relative(m, axis) - relative(own, axis)).abs() < 1e-9);
                }
                match RISE_WITH_HIPS[point - 1] {
                    1.0 => assert!((relative(m, 1) - relative(own, 1)).abs() < 1e-9),
                    0.0 => assert!((m[3 * point + 1] - own[3 * point + 1]).abs() < 1e-9),
                    _ => {}
                }
            }
        }
        // A clean path's fast motion (a 12 Hz wiggle of 0.3 cm across the floor) is taken
        // whole: the Hips travel exactly the path's there.
        let mut wiggling = path.clone();
        for (t, frame) in wiggling.iter_mut().enumerate() {
            frame[hips] += 0.3 * (std::f64::consts::TAU * 12.0 * t as f64 / 60.0).sin();
        }
        let wiggled = with_path_of(
            &pose_frames,
            &wiggling,
            1.0,
            OutputConfig::default().hips_path_hz,
        );
        for (t, (m, p)) in wiggled.iter().zip(&wiggling).enumerate().skip(10).take(220) {
            assert!(
                (m[hips] - p[hips]).abs() < 1e-9,
                "frame {t}: {} vs {}",
                m[hips],
                p[hips]
            );
        }
        // White noise of 0.5 cm on the path's Hips, as a noisy capture's: its fast part is not
        // taken (taken whole, the Hips would step 0.56 cm a frame on average more than
        // `moved`'s; its part under 6 Hz alone moves them 0.05).
        let mut rng = mocap_nn::Rng::new(5);
        let mut noisy = path.clone();
        for frame in &mut noisy {
            frame[hips] += 0.5 * rng.normal();
            frame[hips + 2] += 0.5 * rng.normal();
        }
        // The noise rule calls it noisy, and the difference's fast part is not taken.
        let share = NoiseRule::default().white_share(hips_noise(&noisy));
        assert!(share.abs() < 1e-12, "{} cm of noise", hips_noise(&noisy));
        let denoised = with_path_of(
            &pose_frames,
            &noisy,
            share,
            OutputConfig::default().hips_path_hz,
        );
        for k in [hips, hips + 2] {
            let off: Vec<f64> = denoised
                .iter()
                .zip(&moved)
                .map(|(a, b)| a[k] - b[k])
                .collect();
            let step = off.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / 239.0;
            assert!(step < 0.1, "channel {k}: {step} cm a frame");
        }
        // The path's Hips shaking by 1 cm frame to frame, as a noisy capture's would: the
        // moved pose does not shake with them.
        let mut shaking = path.clone();
        for (t, frame) in shaking.iter_mut().enumerate() {
            frame[hips] += if t % 2 == 0 { 1.0 } else { -1.0 };
        }
        let share = NoiseRule::default().white_share(hips_noise(&shaking));
        assert!(share.abs() < 1e-12, "{} cm of noise", hips_noise(&shaking));
        let shaken = with_path_of(
            &pose_frames,
            &shaking,
            share,
            OutputConfig::default().hips_path_hz,
        );
        for (t, (a, b)) in shaken.iter().zip(&moved).enumerate().skip(10).take(220) {
            assert!(
                (a[hips] - b[hips]).abs() < 0.05,
                "frame {t}: {} vs {}",
                a[hips],
                b[hips]
            );
        }
    }

    #[test]
    fn the_slow_posture_is_the_guides_and_the_motion_above_it_stays_the_networks() {
        // The guide walks a curve; the network's answer stands off it by a random posture
        // (a constant and a 0.2 Hz sway per coordinate, up to 5 cm each), moves with a 8 Hz
        // motion of its own (1 cm) and has root velocities of its own. The cutoff lies between
        // the two.
        const CUTOFF_HZ: f64 = 2.0;
        let guide = features(&walking_a_curve(300, 0.4, |a| {
            Vector3::new(50.0 * a, 0.0, 10.0 * a)
        }));
        let wave = |hz: f64, t: usize, phase: f64| {
            (std::f64::consts::TAU * hz * t as f64 / 60.0 + phase).sin()
        };
        for seed in 1..=4 {
            let mut rng = mocap_nn::Rng::new(seed);
            let mut draw = |scale: f64| scale * (2.0 * rng.uniform() - 1.0);
            let posture: Vec<[f64; 4]> = (0..FEATURE_COUNT)
                .map(|_| [draw(5.0), draw(5.0), draw(3.0), draw(3.0)])
                .collect();
            let fast = |t: usize, c: usize| wave(8.0, t, posture[c][2]);
            let network: Vec<FeatureFrame> = guide
                .iter()
                .enumerate()
                .map(|(t, g)| {
                    std::array::from_fn(|c| {
                        let [offset, sway, phase, _] = posture[c];
                        g[c] + offset + sway * wave(0.2, t, phase) + fast(t, c)
                    })
                })
                .collect();
            let out = with_posture_of(&network, &guide, CUTOFF_HZ);
            for t in 0..300 {
                for c in 0..FEATURE_COUNT {
                    match c {
                        // The guide's posture with the network's fast motion about it: the
                        // Butterworth lets (2/8)^4 of the 8 Hz through and holds back
                        // (0.2/2)^4 of the sway. Within 0.4 s of either end the filter is
                        // still starting from that end's difference, fast part and all
                        // (measured: up to 0.7 cm, gone by frame 22).
                        3..66 => {
                            let off = out[t][c] - (guide[t][c] + fast(t, c));
                            let bound = if (30..270).contains(&t) { 0.02 } else { 1.0 };
                            assert!(
                                off.abs() < bound,
                                "seed {seed} frame {t} channel {c}: {off}"
                            );
                        }
                        // The root's velocities (and the unused first values) are the network's.
                        _ => assert!(out[t][c].to_bits() == network[t][c].to_bits()),
                    }
                }
            }
            // Frames past the guide's end keep their own pose.
            let shorter = with_posture_of(&network, &guide[..200], CUTOFF_HZ);
            assert_eq!(&shorter[200..], &network[200..]);
            // A constant posture goes at every frame, the ends too (the filter starts from the
            // first frame's difference); with no difference the answer is the network's own.
            let offset: Vec<FeatureFrame> = guide
                .iter()
                .map(|g| std::array::from_fn(|c| g[c] + posture[c][0]))
                .collect();
            let moved = with_posture_of(&offset, &guide, CUTOFF_HZ);
            for (t, (m, g)) in moved.iter().zip(&guide).enumerate() {
                for c in 3..66 {
                    assert!(
                        (m[c] - g[c]).abs() < 1e-9,
                        "seed {seed} frame {t} channel {c}"
                    );
                }
            }
            assert_eq!(with_posture_of(&guide, &guide, CUTOFF_HZ), guide);
        }
    }

    #[test]
    fn contacts_grow_to_the_raw_ends_of_each_step_but_take_no_flicker() {
        // One foot point: the low-passed flags hold frames 3..7; the raw ones start at 1, end
        // at 8, and flicker at 11 and 13 with nothing low-passed there.
        let flags = |on: &[usize]| -> Vec<[bool; 4]> {
            (0..16)
                .map(|t| [on.contains(&t), false, false, false])
                .collect()
        };
        let low = flags(&[3, 4, 5, 6]);
        let raw = flags(&[1, 2, 3, 4, 5, 7, 8, 11, 13]);
        let grown = grown_contacts(&low, &raw);
        assert_eq!(grown, flags(&[1, 2, 3, 4, 5, 6, 7, 8]));
        // Contacts of the raw source alone, or none of it, change nothing.
        assert_eq!(grown_contacts(&low, &flags(&[])), low);
        assert_eq!(grown_contacts(&flags(&[]), &raw), flags(&[]));
    }

    #[test]
    fn placed_features_land_on_the_motion_they_came_from() {
        // Walking a curve: the rebuilt positions must start where the motion starts and follow it.
        let motion = walking_a_curve(200, 0.7, |a| {
            Vector3::new(30.0 + 100.0 * a.sin(), 0.0, -20.0 + 100.0 * (1.0 - a.cos()))
        });
        let placed = place(&features(&motion), &motion);
        let worst = motion
            .iter()
            .zip(&placed)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).norm()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "placed {worst} cm away");
    }

    #[test]
    fn the_low_pass_takes_the_buzz_off_the_joints_and_leaves_the_path() {
        // A walk along a curve, every joint shaking 1 cm at 20 Hz (the decoder's buzz is
        // there) and swaying 10 cm at 1 Hz (motion).
        let motion = walking_a_curve(300, 0.4, |a| Vector3::new(50.0 * a, 0.0, 10.0 * a));
        let clean = features(&motion);
        let wave = |hz: f64, t: usize| (std::f64::consts::TAU * hz * t as f64 / 60.0).sin();
        let with = |buzz: f64| -> Vec<FeatureFrame> {
            clean
                .iter()
                .enumerate()
                .map(|(t, f)| {
                    std::array::from_fn(|c| match c {
                        3..66 => f[c] + 10.0 * wave(1.0, t) + buzz * wave(20.0, t),
                        _ => f[c],
                    })
                })
                .collect()
        };
        let smoothed = joints_low_passed(&with(1.0), OutputConfig::default().smooth_hz);
        let swaying = with(0.0);
        for t in 30..270 {
            for c in 0..FEATURE_COUNT {
                let off = (smoothed[t][c] - swaying[t][c]).abs();
                match c {
                    // The sway passes all but its Butterworth loss, (1/8)^4 of it; the buzz
                    // is cut to a few hundredths.
                    3..66 => assert!(off < 0.05, "frame {t} channel {c}: {off} cm off"),
                    // The root's velocities (and the unused first values) are untouched.
                    _ => assert!(off.abs() < 1e-12, "frame {t} channel {c} changed"),
                }
            }
        }
    }
}
