//! The writer: [`Bvh`] to text that reads back to the same values, bit for bit.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use crate::bvh::Bvh;
use crate::error::BvhError;

/// Appends a value in the shortest form that parses back to exactly the same `f64`.
///
/// Whole numbers are written without a fraction, ordinary magnitudes in plain decimal, and
/// very small or large ones with an exponent (every BVH reader we know parses `1e-7`), which
/// keeps files short where `{}` alone would write hundreds of zeros.
pub(crate) fn push_value(out: &mut String, value: f64) {
    let magnitude = value.abs();
    let result = if value.fract() == 0.0 && magnitude < 1e15 {
        // `{}` prints -0.0 as "-0", which reads back as -0.0: the sign survives.
        write!(out, "{value}")
    } else if (1e-5..1e16).contains(&magnitude) {
        write!(out, "{value}")
    } else {
        write!(out, "{value:e}")
    };
    result.expect("writing to a String cannot fail");
}

fn push_triple(out: &mut String, values: &[f64; 3]) {
    for (index, value) in values.iter().enumerate() {
        if index > 0 {
            out.push(' ');
        }
        push_value(out, *value);
    }
}

fn indent(out: &mut String, depth: usize) {
    out.extend(std::iter::repeat_n('\t', depth));
}

/// The whole file as text, LF line ends, tab indentation.
pub(crate) fn to_text(bvh: &Bvh) -> String {
    let joints = bvh.joints();
    // About 12 bytes a value is typical of motion capture; the hierarchy is small.
    let mut out = String::with_capacity(4096 + bvh.values().len() * 12);
    out.push_str("HIERARCHY\n");
    // Depth of each joint, for indentation and for closing blocks.
    let mut depth = vec![0usize; joints.len()];
    let mut open: Vec<usize> = Vec::new();
    for (index, joint) in joints.iter().enumerate() {
        while let Some(&top) = open.last() {
            if Some(top) == joint.parent {
                break;
            }
            close_joint(&mut out, bvh, top, depth[top]);
            open.pop();
        }
        depth[index] = open.len();
        let d = depth[index];
        indent(&mut out, d);
        out.push_str(if joint.parent.is_none() {
            "ROOT "
        } else {
            "JOINT "
        });
        out.push_str(&joint.name);
        out.push('\n');
        indent(&mut out, d);
        out.push_str("{\n");
        indent(&mut out, d + 1);
        out.push_str("OFFSET ");
        push_triple(&mut out, &joint.offset);
        out.push('\n');
        if !joint.channels.is_empty() {
            indent(&mut out, d + 1);
            write!(out, "CHANNELS {}", joint.channels.len()).expect("String write");
            for channel in &joint.channels {
                out.push(' ');
                out.push_str(channel.name());
            }
            out.push('\n');
        }
        open.push(index);
    }
    while let Some(top) = open.pop() {
        close_joint(&mut out, bvh, top, depth[top]);
    }
    out.push_str("MOTION\n");
    writeln!(out, "Frames: {}", bvh.frame_count()).expect("String write");
    out.push_str("Frame Time: ");
    push_value(&mut out, bvh.frame_time());
    out.push('\n');
    for frame in 0..bvh.frame_count() {
        for (index, value) in bvh.frame(frame).iter().enumerate() {
            if index > 0 {
                out.push(' ');
            }
            push_value(&mut out, *value);
        }
        out.push('\n');
    }
    out
}

/// Writes a joint's End Site (if any) and its closing brace.
fn close_joint(out: &mut String, bvh: &Bvh, joint: usize, depth: usize) {
    if let Some(end) = &bvh.joints()[joint].end_site {
        indent(out, depth + 1);
        out.push_str("End Site\n");
        indent(out, depth + 1);
        out.push_str("{\n");
        indent(out, depth + 2);
        out.push_str("OFFSET ");
        push_triple(out, end);
        out.push('\n');
        indent(out, depth + 1);
        out.push_str("}\n");
    }
    indent(out, depth);
    out.push_str("}\n");
}

/// Writes `bytes` to `path` so that no reader ever sees half a file: the bytes go to a
/// temporary file beside it, are flushed to disk, then renamed over `path`. If anything fails,
/// the previous file (if any) is untouched and the temporary file is removed.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), BvhError> {
    let file_name = path
        .file_name()
        .ok_or_else(|| BvhError::io(path, std::io::Error::other("the path names no file")))?;
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(file_name);
    temp_name.push(format!(".{}.tmp", std::process::id()));
    let temp = path.with_file_name(temp_name);
    let result = (|| {
        let mut file = std::fs::File::create(&temp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&temp, path)
    })();
    result.map_err(|error| {
        let _ = std::fs::remove_file(&temp);
        BvhError::io(path, error)
    })
}
