//! `prepare`: clips to a training dataset (the paper's Section 2).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::{
    ClipWindows, DatasetConfig, DatasetWriter, FootSummary, IkSummary, PreparedFile, collect_clips,
    name_below_inputs, prepare_file, shard_of,
};
use mocap_skeleton::{Positions, positions_from_features};
use rayon::prelude::*;
use serde_json::json;

use crate::clip::choose_map;
use crate::output::{print_result, write_output};

/// Arguments of `prepare`.
#[derive(Debug, clap::Args)]
pub(crate) struct PrepareArgs {
    /// BVH files, or folders searched for `.bvh` files.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Joint map of the clips: a built-in name (cmu, cmu-3dsmax, cmu21, bandai), a TOML
    /// file, or `guess` (per clip).
    #[arg(long, default_value = "guess")]
    map: String,
    /// The dataset folder to write (under target/ or a folder of yours).
    #[arg(long)]
    out: PathBuf,
    /// Frames per window, at 60 fps.
    #[arg(long, default_value_t = 240)]
    window: usize,
    /// Frames between window starts.
    #[arg(long, default_value_t = 120)]
    stride: usize,
    /// The fewest frames (at 60 fps) a clip needs: a shorter one is skipped; one shorter
    /// than a window but this long is padded to a window by holding its last pose, and the
    /// held frames are left out of training (`--shortest 240` skips every short clip).
    #[arg(long, default_value_t = 60, value_name = "FRAMES")]
    shortest: usize,
    /// Share of clips held out for validation.
    #[arg(long, default_value_t = 0.1)]
    validation: f64,
    /// Clips whose path below their input folder contains this text go to validation,
    /// whatever the share says: whole actions held out (`--hold-out _run_`). Repeatable.
    #[arg(long, value_name = "TEXT")]
    hold_out: Vec<String>,
    /// Seed of the training / validation split.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Prepare only the I-th of N disjoint parts of the clips (`0/4` to `3/4`), chosen by a
    /// stable hash of each clip's path below its input folder: one array job each, then
    /// `train` on all the folders together.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Also add each clip's mirror image (left and right exchanged), on the clip's side of the
    /// split: twice the motion.
    #[arg(long)]
    mirror: bool,
    /// Also draw one window (source and three bodies) as a PNG contact sheet.
    #[arg(long, value_name = "PNG")]
    contact_sheet: Option<PathBuf>,
    /// Replace the output if it exists.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// `I/N` with `I < N`.
fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let (i, n) = text
        .split_once('/')
        .ok_or("a shard is I/N, as 0/4 (the first of four)")?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .map_err(|_| format!("`{i}` is not a number"))?,
        n.trim()
            .parse()
            .map_err(|_| format!("`{n}` is not a number"))?,
    );
    if i >= n {
        return Err(format!(
            "shard {i} of {n}: shards count from 0 to {}",
            n.max(1) - 1
        ));
    }
    Ok((i, n))
}

/// One line on how an IK stage did.
fn ik_line(stage: &str, summary: &IkSummary) -> String {
    format!(
        "  {stage}: {} frames, {:.1}% converged to 1e-3 cm, mean residual {:.4} cm, worst point {:.3} cm off\n",
        summary.solves,
        100.0 * summary.converged_share(),
        summary.mean_residual(),
        summary.worst
    )
}

/// The skipped clips for a person: clips too short for a window counted (there can be
/// thousands), every other failure listed with its path and error. All are in the manifest.
fn skipped_text(skipped: &[(String, String)], shortest: usize, in_manifest: bool) -> String {
    let short: Vec<&(String, String)> = skipped
        .iter()
        .filter(|(_, why)| why.contains("too short"))
        .collect();
    let mut out = String::new();
    if !short.is_empty() {
        out.push_str(&format!(
            "  skipped {} clips shorter than {shortest} frames at 60 fps ({:.2} s; --shortest), e.g. {}\n",
            short.len(),
            shortest as f64 / 60.0,
            short[0].0
        ));
    }
    let failed: Vec<&(String, String)> = skipped
        .iter()
        .filter(|(_, why)| !why.contains("too short"))
        .collect();
    if !failed.is_empty() {
        out.push_str(&format!("  skipped {} clips that failed:\n", failed.len()));
        for (path, why) in failed {
            out.push_str(&format!("    {path}: {why}\n"));
        }
    }
    if in_manifest && !skipped.is_empty() {
        out.push_str("  (every skipped clip and why: manifest.json, run.skipped)\n");
    }
    out
}

pub(crate) fn run(args: &PrepareArgs) -> anyhow::Result<ExitCode> {
    if args.out.exists() && !args.force {
        bail!("{} exists; pass --force to replace it", args.out.display());
    }
    if !(args.window > 0 && args.stride > 0) {
        bail!("--window and --stride must be positive");
    }
    if !(0.0..=1.0).contains(&args.validation) {
        bail!("--validation must be between 0 and 1");
    }
    // A map named on the command line is read once, before hours of work start.
    let (map, _) = choose_map(&args.map)?;
    let mut clips = collect_clips(&args.inputs).context("finding the clips")?;
    if clips.is_empty() {
        bail!("no .bvh files in {:?}", args.inputs);
    }
    if let Some((i, n)) = args.shard {
        clips.retain(|path| shard_of(&name_below_inputs(path, &args.inputs), n) == i);
        if clips.is_empty() {
            bail!("shard {i}/{n} holds none of the clips (too few clips for {n} shards)");
        }
    }
    if args.shortest < 2 || args.shortest > args.window {
        bail!(
            "--shortest {} must be between 2 and the window ({})",
            args.shortest,
            args.window
        );
    }
    let config = DatasetConfig {
        window: args.window,
        stride: args.stride,
        shortest: args.shortest,
        validation_fraction: args.validation,
        hold_out: args.hold_out.clone(),
        seed: args.seed,
        ..DatasetConfig::paper()
    };
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
    }
    let mut writer = DatasetWriter::create(&args.out, &config)?;
    let bar = ProgressBar::new(clips.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} clips, {msg} ({per_sec}, eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let start = Instant::now();
    let mut skipped: Vec<(String, String)> = Vec::new();
    let mut maps: Vec<String> = Vec::new();
    let (mut normalization, mut legs) = (IkSummary::default(), IkSummary::default());
    let mut feet = FootSummary::default();
    let mut first_window: Option<(String, ClipWindows)> = None;
    let mut rows = 0usize;
    let mut padded = 0usize;
    // Clips are prepared in parallel a chunk at a time and written in order, so memory stays
    // bounded and the output does not depend on scheduling.
    let chunk = 4 * rayon::current_num_threads().max(1);
    for group in clips.chunks(chunk) {
        let results: Vec<Result<PreparedFile, mocap_dataset::DatasetError>> = group
            .par_iter()
            .map(|path| prepare_file(path, map.as_ref(), &config, args.mirror))
            .collect();
        for (path, result) in group.iter().zip(results) {
            let name = path.display().to_string();
            match result {
                Ok(PreparedFile {
                    map,
                    windows,
                    mirrored,
                }) => {
                    // The split, like the shard, from the path below the input folder: the
                    // same clips split the same wherever they are mounted or run from.
                    let split_name = name_below_inputs(path, &args.inputs);
                    writer.add_as(&name, &split_name, &windows)?;
                    if windows.frames < config.window {
                        padded += 1;
                    }
                    for prepared in std::iter::once(&windows).chain(&mirrored) {
                        rows += prepared.starts.len() * prepared.ratios.len();
                        normalization.merge(&prepared.normalization);
                        legs.merge(&prepared.legs);
                        feet.merge(&prepared.feet);
                    }
                    // A mirror image sits on its clip's side of the split: it must not
                    // validate what its original trains.
                    if let Some(mirrored) = &mirrored {
                        writer.add_as(&format!("{name}#mirror"), &split_name, mirrored)?;
                    }
                    if !maps.contains(&map) {
                        maps.push(map);
                    }
                    if first_window.is_none() && args.contact_sheet.is_some() {
                        first_window = Some((name, windows));
                    }
                }
                Err(error) => skipped.push((name, format!("{error:#}"))),
            }
            bar.inc(1);
        }
        bar.set_message(format!("{rows} rows, {} skipped", skipped.len()));
    }
    bar.finish_and_clear();
    if writer.clips() == 0 {
        writer.abandon()?;
        let why = skipped_text(&skipped, config.shortest, false);
        bail!(
            "no clip could be prepared; nothing was written:\n{}",
            why.trim_end()
        );
    }
    let summary = writer.finish(json!({
        "inputs": args.inputs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "map": args.map,
        "shard": args.shard.map(|(i, n)| format!("{i}/{n}")),
        "mirror": args.mirror,
        "maps_used": maps,
        "skipped": skipped.iter().map(|(p, e)| json!({"clip": p, "why": e})).collect::<Vec<_>>(),
    }))?;
    let seconds = start.elapsed().as_secs_f64();
    if let (Some(sheet), Some((name, windows))) = (&args.contact_sheet, &first_window) {
        write_contact_sheet(sheet, name, windows, args.force)?;
        eprintln!("wrote {}", sheet.display());
    }
    let report = json!({
        "out": summary.folder.display().to_string(),
        "clips_read": clips.len(),
        "clips_written": summary.clips,
        "clips_padded": padded,
        "clips_skipped": skipped.iter().map(|(p, e)| json!({"clip": p, "why": e})).collect::<Vec<_>>(),
        "rows": summary.rows,
        "validation_rows": summary.validation_rows,
        "normalization_ik": {"solves": normalization.solves, "converged": normalization.converged_share(), "mean_residual_cm": normalization.mean_residual(), "worst_cm": normalization.worst},
        "feet": {"contact_steps": feet.steps, "steps_over_0.5_cm": feet.steps_over_half_cm, "worst_step_cm": feet.worst_step, "deepest_under_floor_cm": feet.deepest, "frames": feet.frames, "frames_hips_lowered": feet.sunk_frames, "mean_hip_sink_cm": feet.mean_sink(), "deepest_hip_sink_cm": feet.deepest_sink},
        "leg_ik": {"solves": legs.solves, "converged": legs.converged_share(), "mean_residual_cm": legs.mean_residual(), "worst_cm": legs.worst},
        "seconds": seconds,
    });
    let text = if args.json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        // With --mirror every written clip has its mirror image beside it.
        let (written, mirrors) = if args.mirror {
            (summary.clips / 2, " and their mirror images")
        } else {
            (summary.clips, "")
        };
        let mut out = format!(
            "{}: {} rows (windows x {} bodies) from {written} of {} clips{mirrors}, {} rows for validation, in {seconds:.1} s\n",
            summary.folder.display(),
            summary.rows,
            config.ratios.len(),
            clips.len(),
            summary.validation_rows
        );
        if padded > 0 {
            out.push_str(&format!(
                "  {padded} clips shorter than a window ({} frames) padded to one, their last pose held; the held frames are left out of training\n",
                config.window
            ));
        }
        out.push_str(&ik_line("normalization IK", &normalization));
        out.push_str(&ik_line("leg IK", &legs));
        out.push_str(&format!(
            "  planted feet: {} of {} contact steps moved more than 0.5 cm horizontally (worst {:.2} cm); deepest under the floor {:.4} cm; hips lowered to reach on {:.1}% of frames, by {:.2} cm on average there, {:.2} cm at most\n",
            feet.steps_over_half_cm,
            feet.steps,
            feet.worst_step,
            feet.deepest,
            100.0 * feet.sunk_frames as f64 / feet.frames.max(1) as f64,
            feet.mean_sink(),
            feet.deepest_sink
        ));
        out.push_str(&skipped_text(&skipped, config.shortest, true));
        out
    };
    print_result(&text)?;
    Ok(ExitCode::SUCCESS)
}

/// Writes the sheet of `windows`' first window: rows are the source (on the reference body)
/// and three bodies that differ in every group (taken from the training set when present);
/// columns are frames spread over the window; green dots mark the source's foot contacts.
fn write_contact_sheet(
    path: &Path,
    name: &str,
    windows: &ClipWindows,
    force: bool,
) -> anyhow::Result<()> {
    let start = *windows.starts.first().context("the clip has no window")?;
    let range = start..start + windows.window;
    let wanted = [[0.8, 1.8, 0.8], [1.8, 0.8, 1.3], [1.3, 1.3, 1.8]];
    let mut rows: Vec<(String, Vec<Positions>)> = vec![(
        "1.0 1.0 1.0".to_string(),
        positions_from_features(&windows.x[range.clone()]).0,
    )];
    for want in wanted {
        let found = windows
            .ratios
            .iter()
            .position(|r| {
                (r[0] - want[0]).abs() < 1e-9
                    && (r[2] - want[1]).abs() < 1e-9
                    && (r[4] - want[2]).abs() < 1e-9
            })
            .unwrap_or(rows.len().min(windows.ratios.len() - 1));
        let r = windows.ratios[found];
        rows.push((
            format!("{:.1} {:.1} {:.1}", r[0], r[2], r[4]),
            positions_from_features(&windows.y[found][range.clone()]).0,
        ));
    }
    let png = mocap_render::contact_sheet_png(&rows, &windows.contacts[range])?;
    write_output(path, &png, force).with_context(|| format!("contact sheet of {name}"))
}
