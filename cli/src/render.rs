//! `render`: clips side by side as an animated GIF, a page that plays them, or one joint's
//! speed over time ([`mocap_render`]), each figure labelled with its clip.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use mocap_render::{Track, gif_bytes, html_page, trace_png};
use mocap_skeleton::{Body, JOINT_NAMES, canonical_index};

use crate::clip::{choose_map, load_clip};
use crate::output::{print_result, write_output};

/// Arguments of `render`.
#[derive(Debug, clap::Args)]
pub(crate) struct RenderArgs {
    /// BVH clips to show side by side (the source first, then retargeted ones).
    #[arg(required = true)]
    clips: Vec<PathBuf>,
    /// Output files: `.gif` (animated), `.html` (a page that plays them: drag to orbit,
    /// play/pause, frame slider, foot contacts) and/or `.png` (the speed of the `--trace`
    /// joint over time, a panel per clip on one scale: capture noise shows as a shaking
    /// line); repeat for several.
    #[arg(long, required = true)]
    out: Vec<PathBuf>,
    /// The canonical joint whose speed a `.png` traces.
    #[arg(long, default_value = "RightHand")]
    trace: String,
    /// Joint map of the clips: a built-in name, a TOML file, or `guess` (per clip).
    #[arg(long, default_value = "guess")]
    map: String,
    /// Frames per second drawn (the clips are at 60).
    #[arg(long, default_value_t = 30)]
    fps: usize,
    /// Seconds drawn at most (the GIF grows with it), from the start.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// What to call each clip, in order (default: its file name); repeat for several.
    #[arg(long)]
    label: Vec<String>,
    /// Replace outputs that exist.
    #[arg(long)]
    force: bool,
}

/// A clip read from a file as a track: labelled `label`, or its file name; its detail gives
/// its body's ratios to the reference body.
fn read_track(path: &Path, map: &str, label: Option<&str>) -> anyhow::Result<Track> {
    let clip = load_clip(path, map)?;
    let positions = clip.mapped.positions_60fps();
    let ratios = Body::measure_median(&positions).ratios_to(&Body::reference());
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let detail = format!(
        "arms {:.2}, legs {:.2}, spine {:.2}",
        0.5 * (ratios[0] + ratios[1]),
        0.5 * (ratios[2] + ratios[3]),
        ratios[4]
    );
    Ok(Track::new(label.unwrap_or(&name), detail, positions))
}

pub(crate) fn run(args: &RenderArgs) -> anyhow::Result<ExitCode> {
    let said = render_files(
        &args.clips,
        &args.out,
        &Drawing {
            map: &args.map,
            fps: args.fps,
            seconds: args.seconds,
            trace: &args.trace,
            labels: &args.label,
        },
        args.force,
    )?;
    print_result(&said)?;
    Ok(ExitCode::SUCCESS)
}

/// How `render` reads and draws its clips.
pub(crate) struct Drawing<'a> {
    /// The clips' joint map.
    pub(crate) map: &'a str,
    /// Frames per second drawn.
    pub(crate) fps: usize,
    /// Seconds drawn at most.
    pub(crate) seconds: f64,
    /// The canonical joint a `.png` traces.
    pub(crate) trace: &'a str,
    /// What to call the clips, in order; the rest by their file names.
    pub(crate) labels: &'a [String],
}

/// Reads `clips` and writes each of `outs` (`.gif`, `.html` or `.png`); returns what was
/// written.
pub(crate) fn render_files(
    clips: &[PathBuf],
    outs: &[PathBuf],
    drawing: &Drawing<'_>,
    force: bool,
) -> anyhow::Result<String> {
    let Drawing {
        map,
        fps,
        seconds,
        trace,
        labels,
    } = *drawing;
    choose_map(map)?;
    let traced = canonical_index(trace).with_context(|| {
        format!(
            "--trace {trace}: not a canonical joint; one of {}",
            JOINT_NAMES.join(", ")
        )
    })?;
    for out in outs {
        match out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("gif" | "html" | "htm" | "png") => {}
            _ => bail!(
                "--out {}: the format comes from the extension, .gif, .html or .png",
                out.display()
            ),
        }
        if out.exists() && !force {
            bail!("{} exists; pass --force to replace it", out.display());
        }
    }
    if fps == 0 || fps > 60 {
        bail!("--fps must be between 1 and 60, the clips' rate");
    }
    if labels.len() > clips.len() {
        bail!("{} labels for {} clips", labels.len(), clips.len());
    }
    let tracks: Vec<Track> = clips
        .iter()
        .enumerate()
        .map(|(i, p)| read_track(p, map, labels.get(i).map(String::as_str)))
        .collect::<anyhow::Result<_>>()?;
    if let Some(empty) = clips
        .iter()
        .zip(&tracks)
        .find(|(_, t)| t.positions.is_empty())
    {
        bail!("{} has no frame to draw", empty.0.display());
    }
    let longest = tracks.iter().map(|t| t.positions.len()).max().unwrap_or(0);
    let shown = longest.min((seconds * 60.0).round() as usize).max(1);
    // Frames of the 60 fps clips nearest to each drawn instant.
    let frames: Vec<usize> = (0..)
        .map(|k: usize| (k as f64 * 60.0 / fps as f64).round() as usize)
        .take_while(|&f| f < shown)
        .collect();
    let mut written = Vec::new();
    for out in outs {
        let extension = out
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        let bytes = match extension.as_deref() {
            Some("gif") => gif_bytes(&tracks, &frames, fps)?,
            Some("png") => trace_png(&tracks, traced, shown)?,
            _ => html_page(&tracks, &frames, fps)?.into_bytes(),
        };
        write_output(out, &bytes, force)?;
        written.push(format!("{}", out.display()));
    }
    Ok(format!(
        "{}: {} clips, {} frames at {fps} fps ({:.1} s)\n",
        written.join(", "),
        tracks.len(),
        frames.len(),
        frames.len() as f64 / fps as f64
    ))
}
