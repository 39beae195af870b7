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

/// Why bvh_anim 0.4 may refuse a file that is valid BVH: what it is known to reject. A refusal
/// for any other reason fails the test.
fn known_bvh_anim_limit(bytes: &[u8]) -> Option<&'static str> {
    if bytes.starts_with(b"\xEF\xBB\xBF") {
        // It panics on a byte-order mark.
        return Some("byte-order mark");
    }
    if bytes.windows(8).any(|w| w == b"End site") {
        // It knows only `End Site` and panics on the lower-case spelling.
        return Some("`End site` spelled in lower case");
    }
    None
}

/// Reads one file with both readers and compares everything; `Some(why)` when bvh_anim
/// refused it for one of its known limits.
fn check_against_bvh_anim(file: &Path) -> Option<&'static str> {
    let bytes = std::fs::read(file).unwrap();
    let ours = Bvh::from_bytes(&bytes).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    assert!(ours.frame_count() > 0, "{}", file.display());

    let back = Bvh::parse(&ours.to_text()).unwrap();
    assert_eq!(back, ours, "{} does not round-trip", file.display());

    let theirs = match std::panic::catch_unwind(|| bvh_anim::from_bytes(&bytes)) {
        Ok(Ok(theirs)) => theirs,
        refused => {
            let why = match refused {
                Ok(Err(error)) => format!("error: {error}"),
                _ => "panic".to_string(),
            };
            let known = known_bvh_anim_limit(&bytes);
            assert!(
                known.is_some(),
                "{}: bvh_anim refused a file with none of its known limits ({why})",
                file.display()
            );
            return known;
        }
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
    None
}

fn check_all(test: &str, files: &[PathBuf]) {
    let mut refused: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
    for file in files {
        if let Some(why) = check_against_bvh_anim(file) {
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            refused.entry(why).or_default().push(name);
        }
    }
    let count: usize = refused.values().map(Vec::len).sum();
    let mut text = format!(
        "{} clips read and round-tripped; {} agree with bvh_anim 0.4",
        files.len(),
        files.len() - count
    );
    for (why, names) in &refused {
        text.push_str(&format!("; {} refused by it for its {why}", names.len()));
        let shown: Vec<&str> = names.iter().take(3).map(String::as_str).collect();
        text.push_str(&format!(
            " ({}{})",
            shown.join(", "),
            if names.len() > 3 { ", ..." } else { "" }
        ));
    }
    mocap_data::note(test, &text);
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
    check_all(
        "every_clip_reads_agrees_with_bvh_anim_and_round_trips",
        &files,
    );
}

#[test]
fn every_bandai_clip_reads_agrees_with_bvh_anim_and_round_trips() {
    let Some(folder) =
        mocap_data::bandai_folder("every_bandai_clip_reads_agrees_with_bvh_anim_and_round_trips")
    else {
        return;
    };
    let files = mocap_data::bvh_files(&folder);
    assert_eq!(files.len(), 2902);
    check_all(
        "every_bandai_clip_reads_agrees_with_bvh_anim_and_round_trips",
        &files,
    );
}
