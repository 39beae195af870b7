//! Read and write throughput of mocap-io beside bvh_anim, on the same files in the same run.
//!
//! ```text
//! cargo run --release -p mocap-io --features bvh_anim --example bvh_bench -- <folder or file>...
//! ```
//! Files are loaded into memory first, so the figures are parsing and formatting, not disk.
//! Each measurement is the best of three passes over all files.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mocap_io::Bvh;

fn collect(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_dir() {
        let mut entries: Vec<_> = std::fs::read_dir(path)
            .expect("readable folder")
            .map(|e| e.expect("folder entry").path())
            .collect();
        entries.sort();
        for entry in entries {
            collect(&entry, out);
        }
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("bvh"))
    {
        out.push(path.to_path_buf());
    }
}

fn best_of_three(mut pass: impl FnMut()) -> Duration {
    (0..3)
        .map(|_| {
            let start = Instant::now();
            pass();
            start.elapsed()
        })
        .min()
        .expect("three passes")
}

fn report(what: &str, bytes: usize, frames: usize, time: Duration) {
    let seconds = time.as_secs_f64();
    println!(
        "{what:<28} {:>8.1} MB/s {:>12.0} frames/s   ({:.3} s for {:.1} MB, {frames} frames)",
        bytes as f64 / 1e6 / seconds,
        frames as f64 / seconds,
        seconds,
        bytes as f64 / 1e6
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() {
        eprintln!("usage: bvh_bench <folder or file>...");
        std::process::exit(2);
    }
    let mut paths = Vec::new();
    for arg in &args {
        collect(Path::new(arg), &mut paths);
    }
    let files: Vec<Vec<u8>> = paths
        .iter()
        .map(|p| std::fs::read(p).expect("readable file"))
        .collect();
    let bytes: usize = files.iter().map(Vec::len).sum();
    let parsed: Vec<Bvh> = files
        .iter()
        .zip(&paths)
        .map(|(f, p)| Bvh::from_bytes(f).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .collect();
    let frames: usize = parsed.iter().map(Bvh::frame_count).sum();
    println!(
        "{} files, {:.1} MB, {frames} frames",
        files.len(),
        bytes as f64 / 1e6
    );

    let ours = best_of_three(|| {
        for file in &files {
            std::hint::black_box(Bvh::from_bytes(file).expect("parsed above"));
        }
    });
    report("read  mocap-io", bytes, frames, ours);

    // bvh_anim panics on some valid files; count them rather than stop.
    let mut anim_failures = 0;
    let theirs = best_of_three(|| {
        anim_failures = 0;
        for file in &files {
            let result = std::panic::catch_unwind(|| bvh_anim::from_bytes(file));
            if !matches!(result, Ok(Ok(_))) {
                anim_failures += 1;
            }
        }
    });
    report("read  bvh_anim 0.4", bytes, frames, theirs);
    if anim_failures > 0 {
        println!("  (bvh_anim failed on {anim_failures} files)");
    }
    println!(
        "  read speed-up: {:.2}x",
        theirs.as_secs_f64() / ours.as_secs_f64()
    );

    let mut written = 0;
    let ours = best_of_three(|| {
        written = 0;
        for bvh in &parsed {
            written += std::hint::black_box(bvh.to_text()).len();
        }
    });
    report("write mocap-io (exact)", written, frames, ours);

    let anim: Vec<bvh_anim::Bvh> = files
        .iter()
        .filter_map(|f| bvh_anim::from_bytes(f).ok())
        .collect();
    let anim_frames: usize = anim.iter().map(|b| b.frames().len()).sum();
    let mut anim_written = 0;
    let theirs = best_of_three(|| {
        anim_written = 0;
        for bvh in &anim {
            let mut out = Vec::new();
            bvh.write_to(&mut out).expect("in-memory write");
            anim_written += std::hint::black_box(out).len();
        }
    });
    report(
        "write bvh_anim (2 decimals)",
        anim_written,
        anim_frames,
        theirs,
    );
    println!(
        "  write speed-up: {:.2}x",
        theirs.as_secs_f64() / ours.as_secs_f64()
    );
}
