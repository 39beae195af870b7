//! Where the real motion capture is, for tests that need it.
//!
//! Licenses keep the clips out of this repository: tests read the folder named by the
//! environment variable `MOCAP_DATA` (`.ci/run` sets `MOCAP_DATA=../shared/data`). Under
//! `CI=true` a missing folder fails the test; elsewhere the test says it was skipped.
//!
//! Crates outside `tests/` include this one file with
//! `#[path = "../../tests/src/mocap_data.rs"] mod mocap_data;` so every crate applies the same rule.

#![allow(dead_code, unreachable_pub)]

use std::path::{Path, PathBuf};

/// The data folder, or `None` (with a "skipped" line on stderr) when it is absent outside CI.
///
/// # Panics
/// Under `CI=true` when `MOCAP_DATA` is unset or not a folder: CI must never skip these.
pub fn mocap_data(test: &str) -> Option<PathBuf> {
    // cargo runs each test binary inside its crate's folder; a relative MOCAP_DATA (as
    // `.ci/run` sets it) is meant from the workspace root, which is that folder's parent.
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let folder = std::env::var_os("MOCAP_DATA").map(|v| workspace.join(PathBuf::from(v)));
    match folder {
        Some(folder) if folder.is_dir() => Some(folder),
        _ if under_ci() => panic!(
            "{test}: MOCAP_DATA must name the motion-capture folder under CI=true \
             (got {:?})",
            std::env::var_os("MOCAP_DATA")
        ),
        _ => {
            eprintln!(
                "skipped {test}: set MOCAP_DATA to the motion-capture folder (../shared/data)"
            );
            None
        }
    }
}

/// True when running under CI (`CI=true`), where no data test may skip.
pub fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// The unpacked Bandai set (2,902 clips), which `.ci/run` unpacks to
/// `target/mocap-data/bandai-namco-2` with `../shared/data/unpack-bandai.sh target/mocap-data`.
/// `None` (with a "skipped" line) when it is not there outside CI.
///
/// # Panics
/// Under `CI=true` when the set is not unpacked.
pub fn bandai_folder(test: &str) -> Option<PathBuf> {
    mocap_data(test)?;
    let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/mocap-data/bandai-namco-2");
    if folder.join(".complete").exists() {
        return Some(folder);
    }
    assert!(
        !under_ci(),
        "{test}: CI must unpack the Bandai set to {} first",
        folder.display()
    );
    eprintln!(
        "skipped {test}: unpack the Bandai set with ../shared/data/unpack-bandai.sh target/mocap-data"
    );
    None
}

/// Every `.bvh` file below `folder`, sorted, so tests visit them in a stable order.
pub fn bvh_files(folder: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut pending = vec![folder.to_path_buf()];
    while let Some(dir) = pending.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                pending.push(path);
            } else if path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("bvh"))
            {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}
