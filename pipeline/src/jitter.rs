//! Capture noise made to measure: Gaussian jitter on every joint, seeded.

use mocap_nn::Rng;
use mocap_skeleton::Positions;

/// `positions` jittered by `cm` of RMS noise on every joint at every frame (60 fps), white or
/// low-passed at `band_hz` and scaled back to the same size
/// ([`mocap_dataset::filter::coloured_jitter`]), drawn from our generator seeded with `seed`.
/// `eval --jitter` and `retarget --jitter` draw it so: the same seed gives the same noise.
pub fn jittered(positions: &[Positions], cm: f64, band_hz: f64, seed: u64) -> Vec<Positions> {
    let mut rng = Rng::new(seed);
    mocap_dataset::filter::coloured_jitter(positions, cm, band_hz, 60.0, || rng.normal())
}
