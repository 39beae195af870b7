//! Normalization, augmentation and datasets on real clips.
//!
//! Contact feet are held under 0.5 cm a frame on every training body (`prepare`'s summary
//! gives the figures over whole sets, see ARCHITECTURE.md); `cargo run --release -p
//! mocap-dataset --example baseline_report` prints them for a few clips.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_dataset::{NORMALIZE_WEIGHTS, augment, leg_ik, normalize};
use mocap_ik::fitting_ik;
use mocap_skeleton::{
    Body, JOINT_COUNT, JointMap, MappedClip, Motion, PARENTS, Positions, Ratios, body_positions,
    foot_contacts, joint, symmetric_ratios,
};

fn clip_positions(path: &std::path::Path, frames: usize) -> Vec<Positions> {
    let positions = MappedClip::read(path, None).unwrap().positions_60fps();
    positions[..frames.min(positions.len())].to_vec()
}

fn assert_body_lengths(positions: &[Positions], body: &Body, what: &str) {
    for (f, p) in positions.iter().enumerate() {
        for child in 1..JOINT_COUNT {
            let parent = PARENTS[child].unwrap();
            let (l, want) = ((p[child] - p[parent]).norm(), body.length(child));
            assert!(
                (l - want).abs() <= 1e-6 * want,
                "{what}: frame {f} bone {child}: {l} vs {want}"
            );
        }
    }
}

/// (clip, mean and max distance of the normalized joints from the alpha-scaled source, cm).
/// CMU rigs are the reference's own shape; Bandai's proportions differ (its spine is 0.87 of
/// the reference's, its legs 0.95), which the reference body cannot take.
const CLIPS: [(&str, f64, f64); 3] = [
    ("cmu31/pfnn_holden/LocomotionFlat04_000.bvh", 1e-3, 1e-2),
    ("cmu21/content/walk.bvh", 1e-3, 1e-2),
    ("fixtures/bandai22_walk_happy_002.bvh", 3.0, 8.0),
];

#[test]
fn normalized_clips_have_the_reference_body_near_the_scaled_source() {
    let Some(data) =
        mocap_data::mocap_data("normalized_clips_have_the_reference_body_near_the_scaled_source")
    else {
        return;
    };
    let reference = Body::reference();
    for (clip, mean_bound, max_bound) in CLIPS {
        let positions = clip_positions(&data.join(clip), 400);
        let normalized =
            normalize(&positions, &reference, &NORMALIZE_WEIGHTS, fitting_ik()).unwrap();
        assert_body_lengths(&normalized.positions, &reference, clip);
        let (mean, max) = normalized.target_errors();
        eprintln!(
            "{clip}: alpha {:.4}, normalized vs scaled source: mean {mean:.4} cm, max {max:.4} cm",
            normalized.alpha
        );
        assert!(
            mean <= mean_bound && max <= max_bound,
            "{clip}: mean {mean} cm, max {max} cm"
        );
        // The clip stands on the floor: the fitted clip's lowest foot where the targets' is,
        // and the targets' floor at y = 0, within the little a clean clip's own noise lifts
        // the capture floor above the lowest foot.
        let fitted = mocap_skeleton::floor_height(&normalized.positions);
        let targets = mocap_skeleton::floor_height(&normalized.targets);
        assert!(
            (fitted - targets).abs() < 1e-9,
            "{clip}: floor at {fitted}, targets {targets}"
        );
        let capture = mocap_dataset::capture_floor(&normalized.targets);
        assert!(capture.abs() < 1e-9, "{clip}: targets' floor at {capture}");
        assert!(targets.abs() < 0.05, "{clip}: lowest foot at {targets} cm");
    }
}

/// The bones (by child joint) whose direction the baseline's leg IK may change.
const BENT_BY_LEG_IK: [usize; 6] = [
    joint::LEFT_LEG,
    joint::LEFT_FOOT,
    joint::LEFT_TOE,
    joint::RIGHT_LEG,
    joint::RIGHT_FOOT,
    joint::RIGHT_TOE,
];

#[test]
fn augmented_bodies_keep_their_bones_and_identity_keeps_the_upper_body() {
    let Some(data) = mocap_data::mocap_data(
        "augmented_bodies_keep_their_bones_and_identity_keeps_the_upper_body",
    ) else {
        return;
    };
    let reference = Body::reference();
    let positions = clip_positions(&data.join("cmu21/content/walk.bvh"), 400);
    let normalized = normalize(&positions, &reference, &NORMALIZE_WEIGHTS, fitting_ik()).unwrap();
    let contacts = foot_contacts(&normalized.positions);
    for ratios in [
        symmetric_ratios(0.8, 1.8, 0.8),
        symmetric_ratios(1.8, 0.8, 1.3),
        [1.3, 0.8, 1.8, 1.3, 1.0],
    ] {
        let result = augment(&normalized.motion, &contacts, &reference, &ratios, leg_ik());
        assert_body_lengths(&result.positions, &reference.scaled(&ratios), "augmented");
        // The baseline copies local rotations and bends only the legs (thigh, knee, ankle) to
        // plant the feet: every other bone points where the source's does, on any body.
        for (t, (a, b)) in result
            .positions
            .iter()
            .zip(&normalized.positions)
            .enumerate()
        {
            for child in (1..JOINT_COUNT).filter(|j| !BENT_BY_LEG_IK.contains(j)) {
                let parent = PARENTS[child].unwrap();
                let (ours, source) = (a[child] - a[parent], b[child] - b[parent]);
                let turn = ours.cross(&source).norm().atan2(ours.dot(&source));
                assert!(
                    turn < 1e-9,
                    "{ratios:?}: frame {t}: bone {child} turned by {turn} rad"
                );
            }
        }
    }
    // Feet never go under the floor, and contact points move less than 0.5 cm a frame
    // horizontally. (Legs of different lengths, as in the last body above, are not held to
    // that: the root travels by their mean, so the shorter leg's foot must slide.)
    let bodies = [
        [1.0; 5],
        symmetric_ratios(1.8, 0.8, 1.3),
        symmetric_ratios(1.3, 1.3, 1.3),
        symmetric_ratios(0.8, 0.8, 1.8),
    ];
    assert_feet_planted(
        &normalized.motion,
        &contacts,
        "cmu21/content/walk.bvh",
        &bodies,
    );
    // Ratios of one copy the motion: only the legs may bend, to plant the feet, and the hips
    // may sink (at most PLANT_DROP_CM) where a straight stance leg could not reach a held foot;
    // everything above the legs is the normalized pose, shifted down by that sink.
    let same = augment(
        &normalized.motion,
        &contacts,
        &reference,
        &[1.0; 5],
        leg_ik(),
    );
    let mut sunk = 0;
    for (a, b) in same.positions.iter().zip(&normalized.positions) {
        let drop = b[0].y - a[0].y;
        assert!((-1e-9..=mocap_dataset::PLANT_DROP_CM + 1e-9).contains(&drop));
        sunk += usize::from(drop > 1e-9);
        let down = mocap_skeleton::nalgebra::Vector3::new(0.0, drop, 0.0);
        for j in (0..JOINT_COUNT).filter(|j| !BENT_BY_LEG_IK.contains(j)) {
            assert!((a[j] + down - b[j]).norm() < 1e-9, "joint {j} moved");
        }
    }
    eprintln!(
        "identity body: hips lowered on {sunk} of {} frames",
        same.positions.len()
    );
}

/// Augments `motion` onto each body and checks its feet: the hips lowered by at most
/// `PLANT_DROP_CM` from the copy's, never raised; no point under the floor by 0.1 cm or more;
/// each heel and toe in contact on two frames in a row moves less than 0.5 cm horizontally between them, and less than 3 cm vertically (a held foot keeps the motion's
/// heights, which Holden's rule lets change by 1.26 cm a frame, times the leg ratio, up to 1.8).
fn assert_feet_planted(motion: &Motion, contacts: &[[bool; 4]], clip: &str, bodies: &[Ratios]) {
    let reference = Body::reference();
    let (mut steps, mut widest, mut tallest) = (0, 0.0_f64, 0.0_f64);
    for ratios in bodies {
        let result = augment(motion, contacts, &reference, ratios, leg_ik());
        let p = &result.positions;
        let (_, copy) = mocap_dataset::copy_to_body(motion, &reference, ratios);
        for (t, copied) in body_positions(&copy).iter().enumerate() {
            // The hips go no higher than the copy's, and no more than PLANT_DROP_CM lower.
            let drop = copied[0].y - p[t][0].y;
            assert!(
                (-1e-9..=mocap_dataset::PLANT_DROP_CM + 1e-9).contains(&drop),
                "{clip} {ratios:?}: frame {t}: hips lowered by {drop} cm"
            );
            // And that is the sink it reports.
            assert!((drop - result.hip_sinks[t]).abs() < 1e-9);
        }
        for t in 0..p.len() {
            for (k, &j) in mocap_skeleton::CONTACT_JOINTS.iter().enumerate() {
                assert!(
                    p[t][j].y > -0.1,
                    "{clip} {ratios:?}: frame {t} point {k} is {} cm under the floor",
                    -p[t][j].y
                );
                if t + 1 < p.len() && contacts[t][k] && contacts[t + 1][k] {
                    let step = p[t + 1][j] - p[t][j];
                    let (slide, rise) = (step.x.hypot(step.z), step.y.abs());
                    assert!(
                        slide < 0.5 && rise < 3.0,
                        "{clip} {ratios:?}: frame {t} point {k} moves {slide} cm across, {rise} cm up or down"
                    );
                    steps += 1;
                    widest = widest.max(slide);
                    tallest = tallest.max(rise);
                }
            }
        }
    }
    eprintln!(
        "{clip}: {} bodies, {steps} contact steps, largest {widest:.3} cm across, {tallest:.3} cm up or down",
        bodies.len()
    );
}

#[test]
fn contact_feet_stay_planted_on_every_training_body() {
    let Some(data) = mocap_data::mocap_data("contact_feet_stay_planted_on_every_training_body")
    else {
        return;
    };
    let reference = Body::reference();
    for clip in [
        "cmu31/pfnn_holden/LocomotionFlat04_000.bvh",
        "cmu21/content/dance.bvh",
        "cmu21/style/OLD-1.bvh",
        "cmu31/pfnn_holden/LocomotionFlat09_000.bvh",
        "fixtures/bandai22_walk_happy_002.bvh",
    ] {
        let positions = clip_positions(&data.join(clip), usize::MAX);
        let normalized =
            normalize(&positions, &reference, &NORMALIZE_WEIGHTS, fitting_ik()).unwrap();
        let contacts = foot_contacts(&normalized.positions);
        let bodies = mocap_dataset::training_ratios();
        assert_feet_planted(&normalized.motion, &contacts, clip, &bodies);
    }
}

fn load_motion(path: &std::path::Path) -> (Motion, JointMap) {
    let clip = MappedClip::read(path, None).unwrap();
    (clip.motion, clip.map)
}

fn small_config() -> mocap_dataset::DatasetConfig {
    mocap_dataset::DatasetConfig {
        ratios: vec![
            symmetric_ratios(0.8, 1.8, 0.8),
            symmetric_ratios(1.3, 0.8, 1.8),
        ],
        validation_fraction: 0.5,
        ..mocap_dataset::DatasetConfig::paper()
    }
}

/// Writes a dataset of the given clips and returns every file's bytes by name.
fn write_dataset(
    clips: &[std::path::PathBuf],
    folder: &std::path::Path,
) -> std::collections::BTreeMap<String, Vec<u8>> {
    let config = small_config();
    let mut writer = mocap_dataset::DatasetWriter::create(folder, &config).unwrap();
    for clip in clips {
        let (motion, map) = load_motion(clip);
        let windows = mocap_dataset::prepare_clip(&motion, &map, &config).unwrap();
        writer
            .add(&clip.file_name().unwrap().to_string_lossy(), &windows)
            .unwrap();
    }
    writer.finish(serde_json::json!({"test": true})).unwrap();
    std::fs::read_dir(folder)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

#[test]
fn datasets_are_reproducible_split_by_clip_and_hold_real_features() {
    let Some(data) =
        mocap_data::mocap_data("datasets_are_reproducible_split_by_clip_and_hold_real_features")
    else {
        return;
    };
    let clips: Vec<_> = [
        "cmu21/content/dance.bvh",
        "cmu21/content/kick.bvh",
        "cmu21/style/HAPPY.bvh",
        "cmu21/style/OLD-1.bvh",
    ]
    .iter()
    .map(|c| data.join(c))
    .collect();
    let root = std::env::temp_dir().join(format!("mocap-dataset-test-{}", std::process::id()));
    let first = write_dataset(&clips, &root.join("a"));
    let again = write_dataset(&clips, &root.join("b"));
    assert_eq!(
        first.keys().collect::<Vec<_>>(),
        again.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &first {
        assert!(
            bytes == &again[name],
            "{name} differs between two runs on the same input"
        );
    }
    // Shapes, and windows of one clip all on one side of the split.
    let (_, x_shape, x) = mocap_dataset::npy::read(&root.join("a/X.npy")).unwrap();
    let (_, y_shape, y) = mocap_dataset::npy::read(&root.join("a/Y.npy")).unwrap();
    let (_, z_shape, _) = mocap_dataset::npy::read(&root.join("a/Z.npy")).unwrap();
    let (_, f_shape, _) = mocap_dataset::npy::read(&root.join("a/F.npy")).unwrap();
    let (_, index_shape, index) = mocap_dataset::npy::read(&root.join("a/X_index.npy")).unwrap();
    let rows = y_shape[0];
    assert!(rows > 0);
    // X holds each source window once; every body's row points at it, in order.
    let windows = x_shape[0];
    assert_eq!(rows, windows * small_config().ratios.len());
    assert_eq!(x_shape, vec![windows, 240, 69]);
    assert_eq!(index_shape, vec![rows]);
    let x_of_row: Vec<usize> = index
        .chunks(4)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap()) as usize)
        .collect();
    assert!(
        x_of_row
            .iter()
            .enumerate()
            .all(|(row, &w)| w == row / small_config().ratios.len())
    );
    assert_eq!(y_shape, vec![rows, 240, 69]);
    assert_eq!(z_shape, vec![rows, 5]);
    assert_eq!(f_shape, vec![rows, 240, 4]);
    let manifest: serde_json::Value = serde_json::from_slice(&first["manifest.json"]).unwrap();
    let windows = manifest["windows"].as_array().unwrap();
    assert_eq!(windows.len(), rows);
    let mut side = std::collections::HashMap::new();
    for w in windows {
        let previous = side.insert(w["clip"].as_str().unwrap().to_string(), w["split"].clone());
        assert!(
            previous.is_none_or(|p| p == w["split"]),
            "clip {} on both sides",
            w["clip"]
        );
    }
    // Y's features rebuild positions whose bones are the body's (Z's ratios).
    let floats = |bytes: &[u8], row: usize| -> Vec<[f64; 69]> {
        let start = row * 240 * 69 * 4;
        (0..240)
            .map(|t| {
                std::array::from_fn(|k| {
                    f32::from_le_bytes(bytes[start + (t * 69 + k) * 4..][..4].try_into().unwrap())
                        as f64
                })
            })
            .collect()
    };
    for row in [0, rows / 2, rows - 1] {
        let ratios: Vec<f64> = windows[row]["ratios"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let body = Body::reference().scaled(&ratios.try_into().unwrap());
        let (positions, _) = mocap_skeleton::positions_from_features(&floats(&y, row));
        for p in &positions {
            for child in 1..JOINT_COUNT {
                let l = (p[child] - p[PARENTS[child].unwrap()]).norm();
                // f32 storage: a few thousandths of a centimetre.
                assert!(
                    (l - body.length(child)).abs() < 1e-2,
                    "row {row} bone {child}: {l} vs {}",
                    body.length(child)
                );
            }
        }
        let (source, _) = mocap_skeleton::positions_from_features(&floats(&x, x_of_row[row]));
        for p in &source {
            let l = (p[joint::LEFT_LEG] - p[joint::LEFT_UP_LEG]).norm();
            assert!((l - Body::reference().length(joint::LEFT_LEG)).abs() < 1e-2);
        }
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// A clip shorter than a window but at least `shortest` frames makes one window, its last pose
/// held: `real_frames` says how much is motion, the statistics count only that, the held
/// frames stand still; `hold_out` sends named clips to validation. A folder of format 2 (no
/// `real_frames.npy`) opens with every window whole; a format this version does not know is
/// refused.
#[test]
fn short_clips_are_padded_and_marked_and_whole_actions_held_out() {
    let Some(data) =
        mocap_data::mocap_data("short_clips_are_padded_and_marked_and_whole_actions_held_out")
    else {
        return;
    };
    let walk = data.join("fixtures/cmu21_walk.bvh"); // 162 frames at 60 fps
    let kick = data.join("cmu21/content/kick.bvh"); // 296
    let config = mocap_dataset::DatasetConfig {
        validation_fraction: 0.0,
        hold_out: vec!["kick".into()],
        ..small_config()
    };
    let (motion, map) = load_motion(&walk);
    let padded = mocap_dataset::prepare_clip(&motion, &map, &config).unwrap();
    assert_eq!((padded.frames, padded.starts.clone()), (162, vec![0]));
    assert_eq!(padded.x.len(), 240);
    // Held: the body stands still once the smoothed trajectory has settled (three of the
    // facing's Gaussian sigmas past the last real frame): one pose, no root motion (the
    // last three channels are the root's velocities).
    let settled = 162 + 3 * mocap_skeleton::FACING_SIGMA as usize;
    for t in settled..240 {
        let pose_change = (0..66).fold(0f64, |m, c| {
            m.max((padded.x[t][c] - padded.x[239][c]).abs())
        });
        assert!(
            pose_change < 1e-2,
            "frame {t}: the held pose moves {pose_change} cm"
        );
        assert!(
            padded.x[t][66..].iter().all(|v| v.abs() < 1e-4),
            "frame {t}"
        );
    }
    let too_short = mocap_dataset::DatasetConfig {
        shortest: 200,
        ..config.clone()
    };
    let error = mocap_dataset::prepare_clip(&motion, &map, &too_short).unwrap_err();
    assert!(
        error.to_string().contains("too short, a clip needs 200"),
        "{error}"
    );

    let root = std::env::temp_dir().join(format!("mocap-dataset-pad-{}", std::process::id()));
    let folder = root.join("set");
    let mut writer = mocap_dataset::DatasetWriter::create(&folder, &config).unwrap();
    writer.add("walk.bvh", &padded).unwrap();
    let (motion, map) = load_motion(&kick);
    writer
        .add(
            "kick.bvh",
            &mocap_dataset::prepare_clip(&motion, &map, &config).unwrap(),
        )
        .unwrap();
    writer.finish(serde_json::json!({})).unwrap();
    let set = mocap_dataset::Dataset::open(&folder).unwrap();
    let bodies = config.ratios.len();
    assert_eq!(
        set.real_frames,
        [vec![162; bodies], vec![240; bodies]].concat()
    );
    assert_eq!(
        set.validation,
        [vec![false; bodies], vec![true; bodies]].concat()
    );
    // The training statistics are the walk's 162 real frames on each body, no more.
    let (x_moments, y_moments) = set.moments.clone().unwrap();
    assert_eq!(x_moments.count(), 162 * bodies as u64);
    assert_eq!(y_moments.count(), 162 * bodies as u64);

    // The same folder as format 2 wrote it: every window whole.
    let manifest_path = folder.join("manifest.json");
    let text = std::fs::read_to_string(&manifest_path).unwrap();
    std::fs::write(
        &manifest_path,
        text.replace("mocap-retarget dataset 3", "mocap-retarget dataset 2"),
    )
    .unwrap();
    std::fs::remove_file(folder.join("real_frames.npy")).unwrap();
    let old = mocap_dataset::Dataset::open(&folder).unwrap();
    assert!(old.real_frames.iter().all(|&r| r == 240));
    std::fs::write(
        &manifest_path,
        text.replace("mocap-retarget dataset 3", "mocap-retarget dataset 9"),
    )
    .unwrap();
    let error = mocap_dataset::Dataset::open(&folder).unwrap_err();
    let why = std::error::Error::source(&error)
        .map(|s| s.to_string())
        .unwrap_or_default();
    assert!(
        error.to_string().ends_with("manifest.json") && why.contains("dataset 9"),
        "{error}: {why}"
    );
    std::fs::remove_dir_all(root).unwrap();
}

/// The lowest height any contact point reaches, sample by sample (a floor that sinks with noise).
fn lowest_contact_point(positions: &[Positions]) -> f64 {
    positions
        .iter()
        .flat_map(|p| mocap_skeleton::CONTACT_JOINTS.map(|j| p[j].y))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_jittered_clip_keeps_nearly_its_clean_floor() {
    let Some(data) = mocap_data::mocap_data("a_jittered_clip_keeps_nearly_its_clean_floor") else {
        return;
    };
    for (clip, _, _) in CLIPS {
        let clean = clip_positions(&data.join(clip), 2000);
        let (floor, lowest) = (
            mocap_skeleton::floor_height(&clean),
            lowest_contact_point(&clean),
        );
        // A clean clip's floor is where its feet stand (within a few millimetres: a toe's
        // brief dip below its stance height is averaged with the frames around it).
        assert!(
            (floor - lowest).abs() < 0.25,
            "{clip}: floor {floor} cm, lowest point {lowest} cm"
        );
        // 1 cm RMS of Gaussian noise on every joint position (as `eval --jitter 1`): the
        // lowest sample dips 0.7 to 1.8 cm, the floor under half as far.
        for seed in [1, 2] {
            let mut rng = mocap_nn::Rng::new(seed);
            let noisy = mocap_dataset::filter::jittered(&clean, 1.0, || rng.normal());
            let dip = lowest - lowest_contact_point(&noisy);
            let drop = floor - mocap_skeleton::floor_height(&noisy);
            eprintln!("{clip} seed {seed}: lowest point {dip:.3} cm lower, floor {drop:.3} cm");
            assert!(
                dip > 0.5,
                "{clip}: the noise's deepest dip is only {dip} cm"
            );
            assert!(
                drop < 0.5 * dip,
                "{clip}: floor {drop} cm lower, lowest point {dip}"
            );
        }
        // The capture floor, over 8 draws: nearer the clean clip's than floor_height on
        // average and on each draw (mean -0.07 against -0.30 cm on the CMU locomotion clip,
        // -0.01 against -0.14 on the CMU walk, -0.23 against -0.41 on the Bandai walk, whose
        // feet stand longest).
        let clean_capture = mocap_dataset::capture_floor(&clean);
        assert!(
            (clean_capture - floor).abs() < 0.05,
            "{clip}: clean capture floor {clean_capture} cm, floor_height {floor}"
        );
        let (mut raw, mut capture) = (Vec::new(), Vec::new());
        for seed in 10..18 {
            let mut rng = mocap_nn::Rng::new(seed);
            let noisy = mocap_dataset::filter::jittered(&clean, 1.0, || rng.normal());
            raw.push(mocap_skeleton::floor_height(&noisy) - floor);
            capture.push(mocap_dataset::capture_floor(&noisy) - clean_capture);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt();
        eprintln!(
            "{clip}: with 1 cm of jitter floor_height {:+.3} cm (RMS {:.3}), capture_floor {:+.3} (RMS {:.3})",
            mean(&raw),
            rms(&raw),
            mean(&capture),
            rms(&capture)
        );
        assert!(
            mean(&capture).abs() < 0.65 * mean(&raw).abs() && rms(&capture) < rms(&raw),
            "{clip}: capture floor {capture:?} cm off, floor_height {raw:?}"
        );
    }
}

/// The root's distance (cm, RMS over frames) between two normalized clips, along each of x,
/// y and z.
fn root_wander(a: &[Positions], b: &[Positions]) -> [f64; 3] {
    let n = a.len().min(b.len()) as f64;
    [0, 1, 2].map(|axis| {
        let sum: f64 = a
            .iter()
            .zip(b)
            .map(|(p, q)| (p[0][axis] - q[0][axis]).powi(2))
            .sum();
        (sum / n).sqrt()
    })
}

#[test]
fn under_capture_noise_the_normalized_root_stays_where_the_clean_fit_puts_it() {
    let Some(data) = mocap_data::mocap_data(
        "under_capture_noise_the_normalized_root_stays_where_the_clean_fit_puts_it",
    ) else {
        return;
    };
    use mocap_dataset::filter::{EVAL_CUTOFF_HZ, jittered, low_pass};
    // Bandai clips, whose proportions the reference body cannot take exactly: the fit then
    // has a direction it hardly feels (the root forward or back, the spine pitched against
    // it), along which noise pushes the root of an evenly weighted fit.
    let reference = Body::reference();
    let even = [1.0; JOINT_COUNT];
    for (clip, seed) in [
        ("walk_happy_002", 0),
        ("walk_happy_002", 1),
        ("run_normal_040", 0),
    ] {
        let positions = clip_positions(&data.join(format!("fixtures/bandai22_{clip}.bvh")), 400);
        let mut rng = mocap_nn::Rng::new(seed);
        let noisy = low_pass(
            &jittered(&positions, 1.0, || rng.normal()),
            EVAL_CUTOFF_HZ,
            60.0,
        );
        let wander = |weights: &[f64; JOINT_COUNT]| {
            let clean = normalize(&positions, &reference, weights, fitting_ik()).unwrap();
            let noisy = normalize(&noisy, &reference, weights, fitting_ik()).unwrap();
            root_wander(&noisy.positions, &clean.positions)
        };
        let (weighted, evenly) = (wander(&NORMALIZE_WEIGHTS), wander(&even));
        eprintln!(
            "{clip} seed {seed}: root wander {weighted:.3?} cm, evenly weighted {evenly:.3?}"
        );
        // Measured: the forward axis (z) 0.44-0.62 cm against 0.66-0.83 evenly weighted,
        // across 0.16-0.18 against 0.19-0.21; the height 0.36-0.53 either way. On 30 Bandai validation clips (standing
        // actions most of them; 1 cm of jitter low-passed, arms 0.8 / legs 1.3) the forward
        // wander was 1.42 cm evenly weighted.
        assert!(
            weighted.iter().all(|&w| w < 0.7),
            "{clip} seed {seed}: {weighted:?}"
        );
        assert!(
            weighted[2] < 0.8 * evenly[2],
            "{clip} seed {seed}: {weighted:?} against {evenly:?} evenly weighted"
        );
    }
}

#[test]
fn under_capture_noise_alpha_stays_the_clean_clips_and_a_cleaned_clip_keeps_its_grounding() {
    let Some(data) = mocap_data::mocap_data(
        "under_capture_noise_alpha_stays_the_clean_clips_and_a_cleaned_clip_keeps_its_grounding",
    ) else {
        return;
    };
    use mocap_dataset::{Grounding, floor_and_scale, normalize_on};
    let reference = Body::reference();
    for (clip, _, _) in CLIPS {
        let clean = clip_positions(&data.join(clip), 1200);
        let (_, clean_alpha) = floor_and_scale(&clean, &reference, &NORMALIZE_WEIGHTS).unwrap();
        // The bones measured as they are, noise and all: the median of each bone's length.
        let plain_alpha = |positions: &[Positions]| {
            let body = Body::measure_median(positions);
            mocap_procrustes::paper_scale(&body.tpose(), &reference.tpose(), &NORMALIZE_WEIGHTS)
                .unwrap()
                .alpha
        };
        let (mut plain, mut read) = (0.0, 0.0);
        let draws = 16;
        for seed in 0..draws {
            let mut rng = mocap_nn::Rng::new(seed);
            let noisy = mocap_dataset::filter::jittered(&clean, 1.0, || rng.normal());
            let (_, alpha) = floor_and_scale(&noisy, &reference, &NORMALIZE_WEIGHTS).unwrap();
            plain += (plain_alpha(&noisy) / plain_alpha(&clean) - 1.0) / draws as f64;
            read += (alpha / clean_alpha - 1.0) / draws as f64;
        }
        eprintln!(
            "{clip}: with 1 cm of jitter alpha {:+.3} % off (the bones as measured: {:+.3} %)",
            100.0 * read,
            100.0 * plain
        );
        // Noise lengthens the measured bones, which lowers alpha by about 0.2 %; with the
        // lengthening taken out it stays within 0.05 % (the CMU locomotion clip +0.008, the
        // CMU walk -0.039, the Bandai walk +0.048; over 16 draws, as the CMU walk is 162
        // frames, whose medians move from draw to draw).
        assert!(plain < -1e-3, "{clip}: the plain bones moved alpha {plain}");
        assert!(
            read.abs() < 0.3 * plain.abs(),
            "{clip}: alpha {read} off, plain {plain}"
        );

        // A clip normalized on its own grounding is the clip normalized, to the last bit; a
        // normalized clip normalized again on the reference stays where it is.
        let normalized = normalize(&clean, &reference, &NORMALIZE_WEIGHTS, fitting_ik()).unwrap();
        let again = normalize_on(
            &clean,
            normalized.grounding(),
            &reference,
            &NORMALIZE_WEIGHTS,
            fitting_ik(),
        )
        .unwrap();
        assert_eq!(again.positions, normalized.positions, "{clip}");
        let on_reference = normalize_on(
            &normalized.positions,
            Grounding::ON_REFERENCE,
            &reference,
            &NORMALIZE_WEIGHTS,
            fitting_ik(),
        )
        .unwrap();
        let (mean, max) = on_reference.target_errors();
        assert!(mean < 1e-3 && max < 1e-2, "{clip}: {mean} / {max} cm");
        let moved = (on_reference.positions.iter().zip(&normalized.positions))
            .flat_map(|(a, b)| (0..JOINT_COUNT).map(move |j| (a[j] - b[j]).norm()))
            .fold(0.0, f64::max);
        assert!(moved < 1e-2, "{clip}: moved {moved} cm");
        // A grounding that is not one is refused.
        let bad = Grounding {
            floor: f64::NAN,
            alpha: 1.0,
        };
        assert!(normalize_on(&clean, bad, &reference, &NORMALIZE_WEIGHTS, fitting_ik()).is_err());
    }
}
