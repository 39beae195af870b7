//! Every real clip under `$MOCAP_DATA`: read, compared with bvh_anim as an independent
//! reference, and written back exactly.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_io::Bvh;

/// bvh_anim keeps `f32`; a value agrees when it is within two f32 rounding steps of ours.
fn agrees(ours: f64, theirs: f32) -> bool {
    (ours - f64::from(theirs)).abs() <= 2.5e-7 * ours.abs().max(1e-30)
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
    let mut compared = 0;
    let mut anim_refused = Vec::new();
    for file in &files {
        let bytes = std::fs::read(file).unwrap();
        let ours = Bvh::from_bytes(&bytes).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        assert!(ours.frame_count() > 0, "{}", file.display());

        let back = Bvh::parse(&ours.to_text()).unwrap();
        assert_eq!(back, ours, "{} does not round-trip", file.display());

        let theirs = match std::panic::catch_unwind(|| bvh_anim::from_bytes(&bytes)) {
            Ok(Ok(theirs)) => theirs,
            _ => {
                anim_refused.push(file.clone());
                continue;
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
        compared += 1;
    }
    eprintln!(
        "{} clips read and round-tripped; {compared} agree with bvh_anim; bvh_anim refused {:?}",
        files.len(),
        anim_refused
    );
    // bvh_anim reads plain MotionBuilder-style files; it must have checked most of them.
    assert!(
        compared * 10 >= files.len() * 8,
        "bvh_anim compared only {compared} files"
    );
}
