//! The opt-in `openblas` build (`--features openblas`: products through the system's OpenBLAS,
//! Debian's libopenblas-dev) passes this crate's own checks: its unit tests, every gradient
//! against central differences, and training. It is built in its own target folder, as a user
//! would build it, by the cargo running this test.

#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::Path;
use std::process::Command;

#[test]
fn the_openblas_build_passes_the_crates_checks() {
    let test = "the_openblas_build_passes_the_crates_checks";
    if !mocap_data::tool_runs(
        test,
        "pkg-config",
        &["--exists", "openblas"],
        "no OpenBLAS to link (Debian: libopenblas-dev)",
    ) {
        return;
    }
    let target = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/openblas");
    let out = Command::new(env!("CARGO"))
        .args(["test", "--release", "--locked", "-p", "mocap-nn"])
        .args(["--features", "openblas", "--lib", "--test", "gradients"])
        .args(["--test", "training"])
        .env("CARGO_TARGET_DIR", &target)
        .output()
        .expect("cargo runs");
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{log}");
    // The build ran the checks, not nothing: the gradient checks' own names are in its log.
    assert!(log.contains("test result: ok"), "{log}");
    assert!(!log.contains(" 0 passed"), "{log}");
}
