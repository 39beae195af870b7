//! Properties of the reader and writer on random hierarchies, values and bytes.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use mocap_io::{Bvh, Channel, Joint};
use proptest::prelude::*;

/// Any finite f64, with the awkward ones (zeros of both signs, tiny, huge, whole) made likely.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1e3..1e3f64,
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => (-1e6..1e6f64).prop_map(f64::trunc),
        1 => any::<f64>().prop_filter("finite", |v| v.is_finite()),
        1 => -1e-300..1e-300f64,
    ]
}

fn channels() -> impl Strategy<Value = Vec<Channel>> {
    prop::collection::vec(prop::sample::select(Channel::ALL.to_vec()), 0..=6)
}

/// A random hierarchy in depth-first order: each joint's parent is on the current path.
fn hierarchy() -> impl Strategy<Value = Vec<Joint>> {
    let joint = (
        any::<prop::sample::Index>(),
        prop::array::uniform3(value()),
        channels(),
        prop::option::of(prop::array::uniform3(value())),
        "[A-Za-z][A-Za-z0-9_:{} ]{0,12}[A-Za-z0-9}]",
    );
    prop::collection::vec(joint, 1..12).prop_map(|specs| {
        let mut joints: Vec<Joint> = Vec::new();
        let mut path: Vec<usize> = Vec::new();
        for (index, (pick, offset, channels, end_site, name)) in specs.into_iter().enumerate() {
            let parent = if index == 0 {
                None
            } else {
                path.truncate(pick.index(path.len()) + 1);
                path.last().copied()
            };
            joints.push(Joint {
                name: format!("{name}{index}"),
                parent,
                offset,
                channels,
                end_site,
            });
            path.push(index);
        }
        // The root needs one channel at least so that frames have values.
        if joints.iter().all(|j| j.channels.is_empty()) {
            joints[0].channels.push(Channel::Xposition);
        }
        joints
    })
}

fn bvh() -> impl Strategy<Value = Bvh> {
    (hierarchy(), 0usize..5, 1e-4..1.0f64).prop_flat_map(|(joints, frames, frame_time)| {
        let count = joints.iter().map(|j| j.channels.len()).sum::<usize>() * frames;
        prop::collection::vec(value(), count).prop_map(move |values| {
            Bvh::new(joints.clone(), frame_time, values).expect("valid by construction")
        })
    })
}

/// Compares bit for bit, so that -0.0 and 0.0 are told apart.
fn same_bits(a: &Bvh, b: &Bvh) -> bool {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    a == b
        && bits(a.values()) == bits(b.values())
        && a.frame_time().to_bits() == b.frame_time().to_bits()
}

proptest! {
    #[test]
    fn write_then_read_gives_the_same_bits(original in bvh()) {
        let text = original.to_text();
        let back = Bvh::parse(&text).unwrap();
        prop_assert!(same_bits(&original, &back), "{text}");
        // Writing again gives the same text: the format is a fixed point.
        prop_assert_eq!(back.to_text(), text);
    }

    #[test]
    fn crlf_and_cr_read_the_same(original in bvh()) {
        let text = original.to_text();
        prop_assert_eq!(&Bvh::parse(&text.replace('\n', "\r\n")).unwrap(), &original);
        prop_assert_eq!(&Bvh::parse(&text.replace('\n', "\r")).unwrap(), &original);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        accepted_input_round_trips(&bytes);
    }

    #[test]
    fn mutated_files_never_panic(
        original in bvh(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..8),
    ) {
        let mut bytes = original.to_text().into_bytes();
        mutate(&mut bytes, &edits);
        accepted_input_round_trips(&bytes);
    }
}

/// The fuzz target's property: no panic, and whatever is accepted writes back to text that
/// reads to the same value.
fn accepted_input_round_trips(bytes: &[u8]) {
    if let Ok(bvh) = Bvh::from_bytes(bytes) {
        let again = Bvh::parse(&bvh.to_text()).expect("written text reads back");
        assert_eq!(again, bvh);
    }
}

/// Applies byte edits: 0 replaces, 1 inserts, 2 deletes.
fn mutate(bytes: &mut Vec<u8>, edits: &[(prop::sample::Index, u8, u8)]) {
    for (at, byte, kind) in edits {
        if bytes.is_empty() {
            bytes.push(*byte);
            continue;
        }
        let at = at.index(bytes.len());
        match kind {
            0 => bytes[at] = *byte,
            1 => bytes.insert(at, *byte),
            _ => {
                bytes.remove(at);
            }
        }
    }
}

/// Mutations of real files, which exercise the reader deeper than random text does.
#[test]
fn mutated_real_files_never_panic() {
    let Some(data) = mocap_data::mocap_data("mutated_real_files_never_panic") else {
        return;
    };
    let files = mocap_data::bvh_files(&data.join("fixtures"));
    assert!(!files.is_empty(), "no fixtures under {}", data.display());
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(64));
    for file in &files {
        // The hierarchy and the first frames hold every kind of token; keep the test quick.
        let text = std::fs::read(file).unwrap();
        let head = text[..text.len().min(12_000)].to_vec();
        let edits =
            prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..16);
        runner
            .run(&edits, |edits| {
                let mut bytes = head.clone();
                mutate(&mut bytes, &edits);
                accepted_input_round_trips(&bytes);
                Ok(())
            })
            .unwrap();
    }
}
