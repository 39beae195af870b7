//! Seeds for the fuzz target `read_bvh`: small valid files in the spellings the reader
//! accepts, and the first frames of each real rig. Without seeds libFuzzer spends its time
//! finding the word `HIERARCHY`; from these it starts inside the grammar.
//!
//! Included by `examples/fuzz_seeds.rs` (which writes them to the corpus folder), by
//! `tests/fuzz_seeds.rs` (which checks that each is valid and round-trips, as the target
//! asserts) and by `tests/reader.rs` (for `SMALL`), with `#[path]`.

use std::path::Path;

/// A three-joint file with a 6-channel root, an End Site, a joint without one, two frames
/// (also the reader tests' base file, `tests/reader.rs`).
pub(crate) const SMALL: &str = "HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT LeftUpLeg
\t{
\t\tOFFSET 10 -5 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -40 0
\t\t}
\t}
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t}
}
MOTION
Frames: 2
Frame Time: 0.0166667
1 2 3 4 5 6 7 8 9 10 11 12
-1 -2 -3 -4 -5 -6 -7 -8 -9 -10 -11 -12
";

/// The seeds, named for the corpus folder: built-in variants, then (when `data` is the
/// motion-capture folder) each fixture's header with its first two frames.
pub(crate) fn seeds(data: Option<&Path>) -> Vec<(String, Vec<u8>)> {
    let variants: Vec<(&str, String)> = vec![
        ("small", SMALL.to_string()),
        ("crlf", SMALL.replace('\n', "\r\n")),
        ("cr", SMALL.replace('\n', "\r")),
        ("spaces", SMALL.replace('\t', "    ")),
        ("bom", format!("\u{feff}{SMALL}")),
        (
            "lower-case",
            SMALL
                .replace("HIERARCHY", "hierarchy")
                .replace("End Site", "end site")
                .replace("MOTION", "motion")
                .replace("CHANNELS", "channels")
                .replace("Zrotation", "zrotation"),
        ),
        (
            "header-spellings",
            SMALL
                .replace("Frame Time: ", "FrameTime:")
                .replace("Frames: 2", "frames:\t2"),
        ),
        (
            "names-and-braces",
            SMALL
                .replace("ROOT Hips\n{", "ROOT mixamorig:Hips {")
                .replace("JOINT LeftUpLeg", "JOINT Left Up Leg")
                .replace("End Site\n\t\t{", "End Site {"),
        ),
        (
            "channel-orders",
            SMALL
                .replace(
                    "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
                    "CHANNELS 6 Yrotation Xrotation Zrotation Zposition Xposition Yposition",
                )
                .replace(
                    "CHANNELS 3 Zrotation Xrotation Yrotation\n\t}",
                    "CHANNELS 2 Xrotation Zrotation\n\t}",
                )
                .replace("10 11 12\n", "10 11\n")
                .replace("-10 -11 -12", "-10 -11"),
        ),
        (
            "zero-frames",
            SMALL
                .split("Frames: 2")
                .next()
                .unwrap_or_default()
                .to_string()
                + "Frames: 0\nFrame Time: 8.333333e-3\n",
        ),
        (
            "exponents",
            SMALL
                .replace("OFFSET 10 -5 0", "OFFSET 1.0e1 -5E0 0.000")
                .replace("1 2 3 4", "1e-3 +2 3.5 -4e+2"),
        ),
    ];
    let mut out: Vec<(String, Vec<u8>)> = variants
        .into_iter()
        .map(|(name, text)| (format!("builtin-{name}.bvh"), text.into_bytes()))
        .collect();
    if let Some(data) = data {
        let mut fixtures: Vec<_> = std::fs::read_dir(data.join("fixtures"))
            .map(|entries| entries.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        fixtures.sort();
        for path in fixtures {
            if path.extension().is_none_or(|e| e != "bvh") {
                continue;
            }
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            if let Some(head) = first_frames(&text, 2) {
                let name = path.file_name().unwrap_or_default().to_string_lossy();
                out.push((format!("fixture-{name}"), head.into_bytes()));
            }
        }
    }
    out
}

/// The file with only its first `frames` frames (its `Frames:` line changed to match): a real
/// header at the size a fuzzer mutates well.
fn first_frames(text: &str, frames: usize) -> Option<String> {
    let motion = text.find("MOTION")?;
    let (header, rest) = text.split_at(motion);
    let mut lines = rest.lines();
    let mut out = header.to_string();
    let mut total = 0usize;
    for line in lines.by_ref() {
        let lower = line.trim().to_lowercase();
        if let Some(count) = lower.strip_prefix("frames:") {
            total = count.trim().parse().ok()?;
            out.push_str(&format!("Frames: {}\n", total.min(frames)));
        } else {
            out.push_str(line);
            out.push('\n');
        }
        if lower.starts_with("frame time") {
            break;
        }
    }
    for line in lines.take(total.min(frames)) {
        out.push_str(line);
        out.push('\n');
    }
    Some(out)
}
