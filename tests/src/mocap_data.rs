//! Where the real motion capture is, for tests that need it, and how a test says it skipped.
//!
//! Licenses keep the clips out of this repository: tests read the folder named by the
//! environment variable `MOCAP_DATA` (`.ci/run` sets `MOCAP_DATA=../shared/data`). Under
//! `CI=true` a missing folder (or tool) fails the test; elsewhere the test says it was skipped
//! through [`skip`], which `tools/test` (the README's test command) counts and lists at the end:
//! cargo hides a passing test's output, so a skipped test would otherwise pass unseen.
//!
//! Crates outside `tests/` include this one file with
//! `#[path = "../../tests/src/mocap_data.rs"] mod mocap_data;` so every crate applies the same rule.

#![allow(dead_code, unreachable_pub)]

use std::path::{Path, PathBuf};

/// The data folder, or `None` (after [`skip`]) when it is absent outside CI.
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
        _ => {
            let why = match std::env::var_os("MOCAP_DATA") {
                None => "MOCAP_DATA is not set (the motion-capture folder, ../shared/data)".into(),
                Some(v) => format!("MOCAP_DATA={} is not a folder", v.to_string_lossy()),
            };
            skip(test, &why);
            None
        }
    }
}

/// Whether `program` with `args` runs here and succeeds (a tool a test checks our output
/// with); when it does not, the test says it skipped and why ([`skip`]: under CI a failure).
pub fn tool_runs(test: &str, program: &str, args: &[&str], why: &str) -> bool {
    let runs = std::process::Command::new(program)
        .args(args)
        .output()
        .is_ok_and(|o| o.status.success());
    if !runs {
        skip(test, why);
    }
    runs
}

/// Says that `test` did not run its checks, and why.
///
/// Outside CI: a line on stderr, and a line `skipped<TAB>crate<TAB>test<TAB>why` appended to
/// the file named by `MOCAP_TEST_REPORT` when it is set (`tools/test` sets it and prints the
/// count and the list after the run).
///
/// # Panics
/// Under `CI=true`: CI must never skip.
pub fn skip(test: &str, why: &str) {
    assert!(!under_ci(), "{test}: CI must not skip this test: {why}");
    eprintln!("skipped {test}: {why}");
    report("skipped", test, why);
}

/// Leaves a line for the person who runs the tests, printed by `tools/test` after the run
/// (what a passing test measured that they should know, such as files another reader refused).
pub fn note(test: &str, text: &str) {
    eprintln!("{test}: {text}");
    report("note", test, text);
}

fn report(kind: &str, test: &str, text: &str) {
    use std::io::Write;
    let Some(path) = std::env::var_os("MOCAP_TEST_REPORT") else {
        return;
    };
    let line = format!(
        "{kind}\t{}\t{test}\t{}\n",
        env!("CARGO_PKG_NAME"),
        text.replace(['\t', '\n'], " ")
    );
    // One short write in append mode per line, so the test threads' lines do not interleave.
    let written = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut file| file.write_all(line.as_bytes()));
    if let Err(error) = written {
        eprintln!("could not append to MOCAP_TEST_REPORT {path:?}: {error}");
    }
}

/// True when running under CI (`CI=true`), where no data test may skip.
pub fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// The unpacked Bandai set (2,902 clips), which `.ci/run` unpacks to
/// `target/mocap-data/bandai-namco-2` with `../shared/data/unpack-bandai.sh target/mocap-data`.
/// `None` (after [`skip`]) when it is not there outside CI.
///
/// # Panics
/// Under `CI=true` when the set is not unpacked.
pub fn bandai_folder(test: &str) -> Option<PathBuf> {
    mocap_data(test)?;
    let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/mocap-data/bandai-namco-2");
    if folder.join(".complete").exists() {
        return Some(folder);
    }
    skip(
        test,
        &format!(
            "the Bandai set is not unpacked at {}: run ../shared/data/unpack-bandai.sh target/mocap-data",
            folder.display()
        ),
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

/// What the checking scripts print (`forward_numpy.py`, `export_onnx.py --check`): the largest
/// difference from our forward pass and the largest value, as two numbers.
///
/// # Panics
/// When `printed` is not two numbers.
pub fn difference_and_largest(printed: &str) -> [f64; 2] {
    printed
        .split_whitespace()
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("not a number: {printed}"))
        })
        .collect::<Vec<_>>()
        .try_into()
        .unwrap_or_else(|_| panic!("not two numbers: {printed}"))
}

/// BVH text with every joint renamed `bone<i>` (`i` its place in the file), so that a rig can
/// be read by its structure alone; nothing else changes.
pub fn without_names(text: &str) -> String {
    let mut joint = 0;
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let trimmed = line.trim_start();
        let keyword = ["ROOT", "JOINT"]
            .into_iter()
            .find(|k| trimmed.starts_with(k) && trimmed[k.len()..].starts_with([' ', '\t']));
        match keyword {
            Some(keyword) => {
                let indent = &line[..line.len() - trimmed.len()];
                out.push_str(&format!("{indent}{keyword} bone{joint:02}"));
                joint += 1;
            }
            None => out.push_str(line),
        }
        out.push('\n');
    }
    out
}
