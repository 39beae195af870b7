//! Every real clip of every skeleton under `$MOCAP_DATA`: loads, maps onto the canonical body,
//! keeps its bones, round-trips its features; walking feet get their contacts.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::Path;

use mocap_io::Bvh;
use mocap_skeleton::*;

/// The map a clip's folder or file name says it needs.
fn expected_map(path: &Path) -> &'static str {
    let text = path.to_string_lossy();
    if text.contains("bandai") {
        "bandai"
    } else if text.contains("cmu21") {
        "cmu21"
    } else if text.contains("mocapbank") {
        "cmu-3dsmax"
    } else {
        "cmu"
    }
}

struct Loaded {
    motion: Motion,
    map: ResolvedMap,
    positions: Vec<Positions>,
}

fn load(path: &Path) -> Loaded {
    let clip = MappedClip::read(path, None).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(clip.map.name, expected_map(path), "{}", path.display());
    let motion = clip.motion.resample(60.0);
    let positions = clip.resolved.motion_positions(&motion);
    Loaded {
        motion,
        map: clip.resolved,
        positions,
    }
}

#[test]
fn every_clip_maps_keeps_bones_and_round_trips_features() {
    let Some(data) = mocap_data::mocap_data("every_clip_maps_keeps_bones_and_round_trips_features")
    else {
        return;
    };
    let files = mocap_data::bvh_files(&data);
    assert!(files.len() >= 40, "found only {} clips", files.len());
    let mut worst_round_trip: f64 = 0.0;
    let mut worst_features: f64 = 0.0;
    for path in &files {
        let Loaded {
            motion,
            map,
            positions,
        } = load(path);
        assert!((motion.fps() - 60.0).abs() < 1e-12);
        let hips_height = positions
            .iter()
            .map(|p| p[joint::HIPS].y - floor_height(&positions));
        let mean_hips = hips_height.sum::<f64>() / positions.len() as f64;
        // A person in cm, whatever the file's unit: hips between knee and chest height.
        assert!(
            (40.0..130.0).contains(&mean_hips),
            "{}: hips at {mean_hips} cm",
            path.display()
        );

        // Every bone has a person's size in cm, whatever the file's unit (a unit applied twice,
        // or not at all, to a virtual point would show here).
        let body = Body::measure_median(&positions);
        for child in 1..JOINT_COUNT {
            let length = body.length(child);
            assert!(
                (2.0..70.0).contains(&length),
                "{}: bone to {} is {length} cm",
                path.display(),
                JOINT_NAMES[child]
            );
        }

        // Bones the rig holds rigid keep their length over the clip.
        for child in 1..JOINT_COUNT {
            if !map.rigid[child] {
                continue;
            }
            let parent = PARENTS[child].unwrap();
            let lengths: Vec<f64> = positions
                .iter()
                .map(|p| (p[child] - p[parent]).norm())
                .collect();
            let first = lengths[0];
            for (f, l) in lengths.iter().enumerate() {
                assert!(
                    (l - first).abs() <= 1e-6 * first.max(1e-9),
                    "{}: bone {} is {l} at frame {f}, {first} at frame 0",
                    path.display(),
                    JOINT_NAMES[child]
                );
            }
        }

        // Features of 240-frame windows rebuild the positions up to the start pose.
        for window in positions.chunks(240) {
            let values = features(window);
            let (rebuilt, _) = positions_from_features(&values);
            let start = trajectory(window);
            let undo = nalgebra::Rotation3::from_axis_angle(
                &nalgebra::Vector3::y_axis(),
                -start.facing[0],
            );
            for (a, b) in window.iter().zip(&rebuilt) {
                for j in 0..JOINT_COUNT {
                    let error = (undo * (a[j] - start.points[0]) - b[j]).norm();
                    worst_round_trip = worst_round_trip.max(error);
                }
            }
            // And back: features of the rebuilt positions on their trajectory are the same.
            let (rebuilt, rebuilt_trajectory) = positions_from_features(&values);
            let again = features_with_trajectory(&rebuilt, &rebuilt_trajectory);
            for (a, b) in values.iter().zip(&again) {
                for k in 0..FEATURE_COUNT {
                    worst_features = worst_features.max((a[k] - b[k]).abs());
                }
            }
        }
    }
    eprintln!(
        "{} clips; worst round trips: positions {worst_round_trip:.2e} cm, features {worst_features:.2e}",
        files.len()
    );
    assert!(
        worst_round_trip < 1e-4,
        "positions round trip off by {worst_round_trip} cm"
    );
    assert!(
        worst_features < 1e-4,
        "features round trip off by {worst_features}"
    );
}

#[test]
fn the_reference_body_is_the_cmu_rest_pose() {
    let Some(data) = mocap_data::mocap_data("the_reference_body_is_the_cmu_rest_pose") else {
        return;
    };
    let loaded = load(&data.join("cmu31/pfnn_holden/rest.bvh"));
    let measured = Body::measure(&loaded.positions[0]);
    let reference = Body::reference();
    for child in 1..JOINT_COUNT {
        assert!(
            (measured.length(child) - reference.length(child)).abs() < 1e-9,
            "{}: {} vs {}",
            JOINT_NAMES[child],
            measured.length(child),
            reference.length(child)
        );
    }
    // SPEC.md: an adult whose hips stand about 95 cm high.
    assert!(
        (90.0..97.0).contains(&reference.hip_height()),
        "{}",
        reference.hip_height()
    );
}

#[test]
fn walking_feet_are_in_contact_where_they_stand() {
    let Some(data) = mocap_data::mocap_data("walking_feet_are_in_contact_where_they_stand") else {
        return;
    };
    for clip in [
        "cmu21/content/walk.bvh",
        "fixtures/bandai22_walk_happy_002.bvh",
    ] {
        let loaded = load(&data.join(clip));
        let positions = &loaded.positions;
        let contacts = foot_contacts(positions);
        let floor = floor_height(positions);
        for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
            let mut planted = 0;
            let mut flagged = 0;
            for t in 0..positions.len() - 1 {
                let step = (positions[t + 1][j] - positions[t][j]).norm();
                let height = positions[t][j].y - floor;
                // Clearly standing: nearly still and well under the height limit (the heel is
                // the ankle joint, 7 to 8 cm above the floor). Clearly swinging: fast.
                if step < 0.3 && height < 0.6 * CONTACT_HEIGHT_CM[k % 2] {
                    assert!(
                        contacts[t][k],
                        "{clip}: {} standing at frame {t}",
                        CONTACT_NAMES[k]
                    );
                    planted += 1;
                }
                if step > 3.0 {
                    assert!(
                        !contacts[t][k],
                        "{clip}: {} swinging at frame {t}",
                        CONTACT_NAMES[k]
                    );
                }
                flagged += usize::from(contacts[t][k]);
            }
            let share = flagged as f64 / positions.len() as f64;
            assert!(
                planted > 5,
                "{clip}: {} never stands still",
                CONTACT_NAMES[k]
            );
            assert!(
                (0.1..0.9).contains(&share),
                "{clip}: {} in contact {share:.2} of the time",
                CONTACT_NAMES[k]
            );
        }
    }
}

/// The whole Bandai set, when unpacked (`.ci/run` unpacks it to target/mocap-data).
#[test]
fn every_bandai_clip_maps_and_keeps_its_bones() {
    let Some(folder) = mocap_data::bandai_folder("every_bandai_clip_maps_and_keeps_its_bones")
    else {
        return;
    };
    let files = mocap_data::bvh_files(&folder);
    assert_eq!(files.len(), 2902);
    let map = JointMap::builtin("bandai").unwrap();
    for path in &files {
        let bvh = Bvh::read_file(path).unwrap();
        let motion = Motion::from_bvh(&bvh, 1.0).unwrap();
        let resolved = map.resolve(motion.skeleton()).unwrap();
        // Every 10th frame keeps the test quick in debug builds; all bones that the rig
        // holds rigid must agree with the first frame.
        let positions = resolved.motion_positions(&motion);
        for p in positions.iter().step_by(10) {
            for child in (1..JOINT_COUNT).filter(|&c| resolved.rigid[c]) {
                let parent = PARENTS[child].unwrap();
                let (l, l0) = (
                    (p[child] - p[parent]).norm(),
                    (positions[0][child] - positions[0][parent]).norm(),
                );
                assert!(
                    (l - l0).abs() <= 1e-6 * l0,
                    "{}: {}",
                    path.display(),
                    JOINT_NAMES[child]
                );
            }
        }
    }
}

/// The guess places every canonical joint where the hand-written map does, to 0.5 cm over
/// every frame, on one clip of each real rig: read from the names alone (the built-in maps not
/// tried), and read from the structure alone (every joint renamed `bone<i>`, the first frame
/// telling left from right). Where the guess and the map disagree by construction it says so:
/// the hand-written maps of rigs whose hand End Sites have no length put the hand's end at a
/// measured proportion along the hand.
#[test]
fn the_guess_agrees_with_the_hand_written_maps_by_names_and_by_structure() {
    let test = "the_guess_agrees_with_the_hand_written_maps_by_names_and_by_structure";
    let Some(data) = mocap_data::mocap_data(test) else {
        return;
    };
    let files = mocap_data::bvh_files(&data);
    let mut rigs_seen = std::collections::BTreeMap::new();
    for path in &files {
        let map_name = expected_map(path);
        if rigs_seen.contains_key(map_name) {
            continue;
        }
        let text = std::fs::read_to_string(path).unwrap();
        let bvh = Bvh::parse(&text).unwrap();
        let written = MappedClip::new(&bvh, JointMap::builtin(map_name)).unwrap();
        let file_skeleton = Skeleton::from_bvh(&bvh, 1.0).unwrap();
        let by_names = JointMap::guess_from_names(&file_skeleton)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let by_names = MappedClip::new(&bvh, Some(by_names)).unwrap();
        let unnamed = Bvh::parse(&mocap_data::without_names(&text)).unwrap();
        let by_structure = MappedClip::new(&unnamed, None)
            .unwrap_or_else(|e| panic!("{} without names: {e}", path.display()));
        for (reading, guessed) in [("names", by_names), ("structure", by_structure)] {
            assert!(
                (guessed.unit - written.unit).abs() < 1e-9,
                "{} by {reading}: unit {} against {}",
                path.display(),
                guessed.unit,
                written.unit
            );
            let a = written.resolved.motion_positions(&written.motion);
            let b = guessed.resolved.motion_positions(&guessed.motion);
            let mut worst = [0.0f64; JOINT_COUNT];
            for (fa, fb) in a.iter().zip(&b) {
                for j in 0..JOINT_COUNT {
                    worst[j] = worst[j].max((fa[j] - fb[j]).norm());
                }
            }
            let (farthest, distance) = (0..JOINT_COUNT)
                .map(|j| (JOINT_NAMES[j], worst[j]))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .expect("joints");
            mocap_data::note(
                test,
                &format!(
                    "{map_name} ({}): the guess by {reading} is within {distance:.2} cm of the \
                     hand-written map ({farthest}) over {} frames",
                    path.display(),
                    a.len()
                ),
            );
            for j in 0..JOINT_COUNT {
                assert!(
                    worst[j] <= 0.5,
                    "{} by {reading}: {} is {:.2} cm from where the `{map_name}` map puts it",
                    path.display(),
                    JOINT_NAMES[j],
                    worst[j]
                );
            }
        }
        rigs_seen.insert(map_name, ());
    }
    assert_eq!(rigs_seen.len(), 4, "rigs seen: {:?}", rigs_seen.keys());
}
