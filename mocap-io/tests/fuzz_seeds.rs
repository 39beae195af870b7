//! The fuzz target's seeds are valid files that hold the target's property (read, write, read
//! back to the same value), and the real rigs' headers are among them.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;
#[path = "../fuzz/seeds.rs"]
mod seeds;

use mocap_io::Bvh;

#[test]
fn every_seed_reads_and_round_trips() {
    let data = mocap_data::mocap_data("every_seed_reads_and_round_trips");
    let seeds = seeds::seeds(data.as_deref());
    let real = seeds
        .iter()
        .filter(|(n, _)| n.starts_with("fixture-"))
        .count();
    if data.is_some() {
        assert!(real >= 5, "only {real} real headers");
    }
    for (name, bytes) in &seeds {
        let bvh = Bvh::from_bytes(bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            bvh.frame_count() <= 2,
            "{name}: {} frames",
            bvh.frame_count()
        );
        let again = Bvh::parse(&bvh.to_text()).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(again, bvh, "{name}");
        assert!(bytes.len() < 16_384, "{name}: {} bytes", bytes.len());
    }
}
