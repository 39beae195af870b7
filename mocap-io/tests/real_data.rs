//! Every real clip under `$MOCAP_DATA`: read, compared with bvh_anim as an independent
//! reference, and written back exactly.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::{Path, PathBuf};

use mocap_io::Bvh;

/// bvh_anim keeps `f32`; a value agrees when it is within two f32 rounding steps of ours.
fn agrees(ours: f64, theirs: f32) -> bool {
    (ours - f64::from(theirs)).abs() <= 2.5e-7 * ours.abs().max(1e-30)
}

/// Reads one file with both readers and compares everything; `false` when bvh_anim refused it.
fn check_against_bvh_anim(file: &Path) -> bool {
    let bytes = std::fs::read(file).unwrap();
    let ours = Bvh::from_bytes(&bytes).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    assert!(ours.frame_count() > 0, "{}", file.display());

    let back = Bvh::parse(&ours.to_text()).unwrap();
    assert_eq!(back, ours, "{} does not round-trip", file.display());

    let Ok(Ok(theirs)) = std::panic::catch_unwind(|| bvh_anim::from_bytes(&bytes)) else {
        return false;
    };
    let their_joints: Vec<_> = theirs.joints().collect();
    assert_eq!(
        their_joints.len(),
        ours.joints().len(),
        "{}",
        file.display()
    );
    for (mine, their) in ours.joints().iter().zip(&their_joints) {
        let data = their.data();
        assert_eq!(
            mine.name.as_bytes(),
            AsRef::<[u8]>::as_ref(data.name()),
            "{}",
            file.display()
        );
        assert_eq!(
            mine.parent,
            data.parent_index(),
            "{} {}",
            file.display(),
            mine.name
        );
        let offset = data.offset();
        for (a, b) in mine.offset.iter().zip([offset.x, offset.y, offset.z]) {
            assert!(
                agrees(*a, b),
                "{} {}: offset {a} vs {b}",
                file.display(),
                mine.name
            );
        }
        assert_eq!(
            mine.channels.len(),
            data.channels().len(),
            "{}",
            file.display()
        );
        assert_eq!(
            mine.end_site.is_some(),
            data.end_site().is_some(),
            "{}",
            file.display()
        );
    }
    let their_values: Vec<f32> = theirs
        .frames()
        .flat_map(|f| f.as_slice().to_vec())
        .collect();
    assert_eq!(
        their_values.len(),
        ours.values().len(),
        "{}",
        file.display()
    );
    for (index, (a, b)) in ours.values().iter().zip(&their_values).enumerate() {
        assert!(
            agrees(*a, *b),
            "{} value {index}: {a} vs {b}",
            file.display()
        );
    }
    true
}

fn check_all(files: &[PathBuf]) {
    let refused: Vec<&PathBuf> = files
        .iter()
        .filter(|f| !check_against_bvh_anim(f))
        .collect();
    eprintln!(
        "{} clips read and round-tripped; {} agree with bvh_anim; bvh_anim refused {refused:?}",
        files.len(),
        files.len() - refused.len()
    );
    // bvh_anim reads plain MotionBuilder-style files; it must have checked most of them.
    assert!(
        refused.len() * 10 <= files.len() * 2,
        "bvh_anim refused {} files",
        refused.len()
    );
}

#[test]
fn every_clip_reads_agrees_with_bvh_anim_and_round_trips() {
    let Some(data) =
        mocap_data::mocap_data("every_clip_reads_agrees_with_bvh_anim_and_round_trips")
    else {
        return;
    };
    let files = mocap_data::bvh_files(&data);
    assert!(
        files.len() >= 40,
        "expected the CMU and fixture clips, found {}",
        files.len()
    );
    check_all(&files);
}

#[test]
fn every_bandai_clip_reads_agrees_with_bvh_anim_and_round_trips() {
    let Some(folder) = mocap_data::bandai_folder("every_bandai_clip_reads_agrees_with_bvh_anim")
    else {
        return;
    };
    let files = mocap_data::bvh_files(&folder);
    assert_eq!(files.len(), 2902);
    check_all(&files);
}
