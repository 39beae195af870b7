//! `render`: clips side by side as an animated GIF or a self-contained HTML page.
//!
//! Both draw canonical joint positions from our own forward kinematics (through the joint
//! map), so what is drawn is what the pipeline computed; a browser-side BVH parser would
//! misread rigs whose position channels hold offsets (SPEC.md).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use mocap_skeleton::nalgebra::{Rotation3, Vector3};
use mocap_skeleton::{Body, CONTACT_JOINTS, PARENTS, Positions, foot_contacts, joint};
use serde_json::json;

use crate::canvas::{CENTRE, CONTACT, Canvas, FLOOR, LEFT, RIGHT, side_colour};

use crate::clip::{Clip, choose_map};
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
    /// Replace outputs that exist.
    #[arg(long)]
    force: bool,
}

/// One clip to draw.
pub(crate) struct Track {
    /// Shown under the figure.
    pub(crate) label: String,
    /// Canonical joints per frame at 60 fps (cm).
    pub(crate) positions: Vec<Positions>,
    /// Foot contacts per frame.
    pub(crate) contacts: Vec<[bool; 4]>,
}

impl Track {
    /// A clip read from a file; its label gives its body's ratios to the reference body.
    fn read(path: &Path, map: &str) -> anyhow::Result<Track> {
        let clip = Clip::load(path, map)?;
        let positions = clip.mapped.positions_60fps();
        let contacts = foot_contacts(&positions);
        let ratios = Body::measure_median(&positions).ratios_to(&Body::reference());
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(Track {
            label: format!(
                "{name} (arms {:.2}, legs {:.2}, spine {:.2})",
                0.5 * (ratios[0] + ratios[1]),
                0.5 * (ratios[2] + ratios[3]),
                ratios[4]
            ),
            positions,
            contacts,
        })
    }
}

/// A fixed camera looking across the source's direction of travel, figures side by side.
struct Layout {
    /// Yaw of the camera's right axis.
    yaw: f64,
    /// Where each track is shifted so the figures stand side by side (cm, world).
    offsets: Vec<Vector3<f64>>,
}

fn layout(tracks: &[Track]) -> Layout {
    let first = &tracks[0].positions;
    let travel = first[first.len() - 1][joint::HIPS] - first[0][joint::HIPS];
    let across = first[0][joint::LEFT_UP_LEG] - first[0][joint::RIGHT_UP_LEG];
    // Look from the side of the travel; a clip that stays in place is seen from the front.
    let forward = if travel.x.hypot(travel.z) > 50.0 {
        Vector3::new(travel.x, 0.0, travel.z).normalize()
    } else {
        Vector3::new(-across.z, 0.0, across.x).normalize()
    };
    let yaw = forward.z.atan2(forward.x);
    // In the page, figures stand 90 cm apart across the travel (the viewer orbits to see
    // them apart), each starting where the first starts.
    let toward_viewer = Vector3::new(-forward.z, 0.0, forward.x);
    let offsets = tracks
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let start = t.positions[0][joint::HIPS];
            let base = first[0][joint::HIPS];
            Vector3::new(base.x - start.x, 0.0, base.z - start.z)
                + toward_viewer * (0.0 - 90.0 * i as f64)
        })
        .collect();
    Layout { yaw, offsets }
}

/// Pixels of one figure's panel in the GIF.
const PANEL_WIDTH: usize = 320;
const GIF_HEIGHT: usize = 360;
/// Pixels per centimetre in the GIF: a body with 1.8 times the legs and spine still fits.
const GIF_SCALE: f64 = 1.05;
/// Camera elevation, radians.
const TILT: f64 = 0.25;

/// The GIF: one panel per clip, side by side, each camera following its figure's hips from
/// the side of the source's travel, so that strides and planted feet read at a glance (the
/// floor marks, every 50 cm, scroll under a figure that travels).
fn write_gif(
    path: &Path,
    tracks: &[Track],
    frames: &[usize],
    fps: usize,
    force: bool,
) -> anyhow::Result<()> {
    let palette_colours: [[u8; 3]; 7] = [
        [255, 255, 255],
        FLOOR,
        CENTRE,
        LEFT,
        RIGHT,
        CONTACT,
        [0, 0, 0],
    ];
    let palette: Vec<u8> = palette_colours.iter().flatten().copied().collect();
    let width = PANEL_WIDTH * tracks.len();
    let to_camera = Rotation3::from_axis_angle(&Vector3::y_axis(), layout(tracks).yaw);
    let mut bytes = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut bytes, width as u16, GIF_HEIGHT as u16, &palette)
            .context("GIF header")?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .context("GIF header")?;
        for &t in frames {
            let mut canvas = Canvas::new(width, GIF_HEIGHT);
            for (panel, track) in tracks.iter().enumerate() {
                let f = t.min(track.positions.len() - 1);
                let hips = track.positions[f][joint::HIPS];
                let left = (panel * PANEL_WIDTH) as f64;
                let project = |p: Vector3<f64>| {
                    let q = to_camera * Vector3::new(p.x - hips.x, p.y, p.z - hips.z);
                    let up = q.y * TILT.cos() + q.z * TILT.sin();
                    (
                        left + PANEL_WIDTH as f64 / 2.0 + q.x * GIF_SCALE,
                        GIF_HEIGHT as f64 - 30.0 - up * GIF_SCALE,
                    )
                };
                // Floor marks every 50 cm along the view, fixed to the floor.
                let along = (to_camera * Vector3::new(hips.x, 0.0, hips.z)).x;
                for k in -4..=4 {
                    let x = (along / 50.0).round() * 50.0 + 50.0 * k as f64 - along;
                    let a = to_camera.inverse() * Vector3::new(x, 0.0, -60.0)
                        + Vector3::new(hips.x, 0.0, hips.z);
                    let b = to_camera.inverse() * Vector3::new(x, 0.0, 60.0)
                        + Vector3::new(hips.x, 0.0, hips.z);
                    let (pa, pb) = (project(a), project(b));
                    if pa.0.min(pb.0) > left + 2.0
                        && pa.0.max(pb.0) < left + PANEL_WIDTH as f64 - 2.0
                    {
                        canvas.line(pa, pb, FLOOR);
                    }
                }
                let pose = &track.positions[f];
                for j in 1..pose.len() {
                    let parent = PARENTS[j].expect("only the root has none");
                    canvas.line(project(pose[parent]), project(pose[j]), side_colour(j));
                }
                for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
                    if track.contacts[f][k] {
                        let (x, y) = project(pose[j]);
                        canvas.dot(x.round() as i64, y.round() as i64, 3, CONTACT);
                    }
                }
                canvas.text(
                    panel * PANEL_WIDTH + 8,
                    8,
                    &format!("{}", panel + 1),
                    CENTRE,
                );
                if panel > 0 {
                    canvas.line((left, 0.0), (left, GIF_HEIGHT as f64), FLOOR);
                }
            }
            canvas.text(width - 50, 8, &format!("{:.2}", t as f64 / 60.0), CENTRE);
            let indices: Vec<u8> = canvas
                .pixels
                .chunks_exact(3)
                .map(|rgb| palette_colours.iter().position(|c| c == rgb).unwrap_or(6) as u8)
                .collect();
            let mut frame =
                gif::Frame::from_indexed_pixels(width as u16, GIF_HEIGHT as u16, indices, None);
            frame.delay = (100 / fps.max(1)) as u16;
            encoder.write_frame(&frame).context("GIF frame")?;
        }
    }
    write_output(path, &bytes, force)
}

/// The page: the data as JSON in the page, and a small canvas viewer (no library, no network).
fn html_page(tracks: &[Track], frames: &[usize], fps: usize) -> String {
    let layout = layout(tracks);
    let data = json!({
        "fps": fps,
        "parents": PARENTS.iter().map(|p| p.map_or(-1, |p| p as i64)).collect::<Vec<_>>(),
        "contactJoints": CONTACT_JOINTS,
        "yaw": layout.yaw,
        "tracks": tracks.iter().zip(&layout.offsets).map(|(t, o)| json!({
            "label": t.label,
            // x, y, z per joint per frame, in cm to 0.1 mm.
            "positions": frames.iter().map(|&f| {
                let f = f.min(t.positions.len() - 1);
                t.positions[f].iter().flat_map(|p| { let q = p + o; [q.x, q.y, q.z] }).map(|v| (v * 100.0).round() / 100.0).collect::<Vec<f64>>()
            }).collect::<Vec<_>>(),
            "contacts": frames.iter().map(|&f| {
                let c = t.contacts[f.min(t.contacts.len() - 1)];
                c.iter().enumerate().map(|(k, &b)| u8::from(b) << k).sum::<u8>()
            }).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    });
    HTML_TEMPLATE.replace("/*DATA*/null", &data.to_string().replace("</", "<\\/"))
}

const HTML_TEMPLATE: &str = include_str!("render.html");

pub(crate) fn run(args: &RenderArgs) -> anyhow::Result<ExitCode> {
    let said = render_files(
        &args.clips,
        &args.out,
        &Drawing {
            map: &args.map,
            fps: args.fps,
            seconds: args.seconds,
            trace: &args.trace,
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
    } = *drawing;
    choose_map(map)?;
    let traced = crate::trace::joint_named(trace)?;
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
    let tracks: Vec<Track> = clips
        .iter()
        .map(|p| Track::read(p, map))
        .collect::<anyhow::Result<_>>()?;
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
        match extension.as_deref() {
            Some("gif") => write_gif(out, &tracks, &frames, fps, force)?,
            Some("png") => write_output(
                out,
                &crate::trace::trace_png(&tracks, traced, shown)?,
                force,
            )?,
            _ => write_output(out, html_page(&tracks, &frames, fps).as_bytes(), force)?,
        }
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
