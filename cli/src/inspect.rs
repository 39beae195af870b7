//! `inspect`: what a clip holds and how the pipeline reads it.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use mocap_io::Channel;
use mocap_skeleton::{
    Body, BoneGroup, CONTACT_NAMES, JOINT_COUNT, JOINT_NAMES, Motion, foot_contacts,
};
use serde_json::json;

use crate::clip::{Clip, MapOrigin};
use crate::output::{print_result, write_output};

/// Arguments of `inspect`.
#[derive(Debug, clap::Args)]
pub(crate) struct InspectArgs {
    /// The BVH clip.
    clip: PathBuf,
    /// Joint map: a built-in name (cmu, cmu-3dsmax, cmu21, bandai), a TOML file, or `guess`.
    #[arg(long, default_value = "guess")]
    map: String,
    /// Also write every joint's world position at every frame, as the file is (its units,
    /// axes and frame rate), to this CSV file: `frame,joint,x,y,z`.
    #[arg(long, value_name = "CSV")]
    positions: Option<PathBuf>,
    /// Print the joint map as TOML (a starting point for a map file of one's own).
    #[arg(long)]
    print_map: bool,
    /// Print a JSON report instead of text.
    #[arg(long)]
    json: bool,
    /// Replace the --positions file if it exists.
    #[arg(long)]
    force: bool,
}

pub(crate) fn run(args: &InspectArgs) -> anyhow::Result<ExitCode> {
    let clip = Clip::load(&args.clip, &args.map)?;
    if let Some(csv) = &args.positions {
        let text = positions_csv(&clip)?;
        write_output(csv, text.as_bytes(), args.force)?;
        eprintln!(
            "wrote {} ({} frames x {} joints)",
            csv.display(),
            clip.bvh.frame_count(),
            clip.bvh.joints().len()
        );
    }
    let report = Report::new(&clip);
    let mut out = if args.json {
        serde_json::to_string_pretty(&report.json(&clip))? + "\n"
    } else {
        report.text(&clip)
    };
    if args.print_map {
        out.push('\n');
        out.push_str(&clip.mapped.map.to_toml());
    }
    print_result(&out)?;
    Ok(ExitCode::SUCCESS)
}

/// World positions in the file's own units and frame rate, joints by their names.
fn positions_csv(clip: &Clip) -> anyhow::Result<String> {
    let motion = Motion::from_bvh(&clip.bvh, 1.0).context("reading the clip in file units")?;
    let names = motion.skeleton().names();
    let mut out = String::with_capacity(64 * names.len() * motion.frame_count() + 32);
    out.push_str("frame,joint,x,y,z\n");
    for (frame, positions) in motion.world_positions().iter().enumerate() {
        for (name, p) in names.iter().zip(positions) {
            writeln!(out, "{frame},{},{},{},{}", csv_field(name), p.x, p.y, p.z)?;
        }
    }
    Ok(out)
}

/// Quotes a name that holds a comma or a quote (RFC 4180).
fn csv_field(name: &str) -> String {
    if name.contains([',', '"', '\n']) {
        format!("\"{}\"", name.replace('"', "\"\""))
    } else {
        name.to_string()
    }
}

/// What inspect computes once and shows as text or JSON.
struct Report {
    body: Body,
    contacts: Vec<[bool; 4]>,
}

impl Report {
    fn new(clip: &Clip) -> Report {
        let positions = clip.mapped.positions_60fps();
        Report {
            body: Body::measure_median(&positions),
            contacts: foot_contacts(&positions),
        }
    }

    fn origin(clip: &Clip) -> String {
        match &clip.origin {
            MapOrigin::BuiltIn => "built-in".to_string(),
            MapOrigin::File(path) => format!("from {}", path.display()),
            MapOrigin::Guessed if clip.mapped.map.name == "guess" => {
                "guessed from the joint names".to_string()
            }
            MapOrigin::Guessed => "built-in, chosen because it fits".to_string(),
        }
    }

    fn text(&self, clip: &Clip) -> String {
        let bvh = &clip.bvh;
        let motion = &clip.mapped.motion;
        let mut out = String::new();
        let _ = writeln!(out, "{}", clip_name(clip));
        let _ = writeln!(
            out,
            "  frames     {} at {} fps ({:.2} s), {} joints, {} channels",
            bvh.frame_count(),
            motion.fps(),
            motion.duration(),
            bvh.joints().len(),
            bvh.channel_count()
        );
        let _ = writeln!(out, "  units      {} cm per file unit", clip.mapped.unit);
        out.push_str("  hierarchy\n");
        let skeleton = motion.skeleton();
        for (j, joint) in bvh.joints().iter().enumerate() {
            let depth = skeleton.ancestors(j).count() - 1;
            let end = if joint.end_site.is_some() {
                " + End Site"
            } else {
                ""
            };
            let _ = writeln!(
                out,
                "    {}{} [{}]{end}",
                "  ".repeat(depth),
                joint.name,
                channel_summary(&joint.channels)
            );
        }
        let _ = writeln!(
            out,
            "  joint map  {} ({})",
            clip.mapped.map.name,
            Report::origin(clip)
        );
        for (i, point) in clip.mapped.resolved.points.iter().enumerate() {
            let _ = writeln!(out, "    {:<13} <- {}", JOINT_NAMES[i], point.source);
        }
        let unmapped = clip.mapped.resolved.unmapped_joints(skeleton);
        if !unmapped.is_empty() {
            let _ = writeln!(
                out,
                "    not mapped (they still move the others): {}",
                unmapped.join(", ")
            );
        }
        let loose: Vec<&str> = (1..JOINT_COUNT)
            .filter(|&c| !clip.mapped.resolved.rigid[c])
            .map(|c| JOINT_NAMES[c])
            .collect();
        if !loose.is_empty() {
            let _ = writeln!(
                out,
                "    bones whose length the rig does not fix (a helper joint between moves): {}",
                loose.join(", ")
            );
        }
        let ratios = self.body.ratios_to(&Body::reference());
        let ratio_text: Vec<String> = BoneGroup::ALL
            .iter()
            .map(|g| format!("{} {:.2}", g.name(), ratios[*g as usize]))
            .collect();
        let _ = writeln!(
            out,
            "  body       hips {:.1} cm above the floor in a T-pose; ratios to the reference: {}",
            self.body.hip_height(),
            ratio_text.join(", ")
        );
        out.push_str(&contact_timeline(&self.contacts));
        out
    }

    fn json(&self, clip: &Clip) -> serde_json::Value {
        let bvh = &clip.bvh;
        let joints: Vec<_> = bvh
            .joints()
            .iter()
            .map(|j| {
                json!({
                    "name": j.name,
                    "parent": j.parent.map(|p| bvh.joints()[p].name.clone()),
                    "channels": j.channels.iter().map(|c| c.name()).collect::<Vec<_>>(),
                    "end_site": j.end_site,
                })
            })
            .collect();
        let map: serde_json::Map<String, serde_json::Value> = clip
            .mapped
            .resolved
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| (JOINT_NAMES[i].to_string(), json!(p.source.to_string())))
            .collect();
        let ratios = self.body.ratios_to(&Body::reference());
        let contacts: serde_json::Map<String, serde_json::Value> = CONTACT_NAMES
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let flags: String = self
                    .contacts
                    .iter()
                    .map(|c| if c[k] { '1' } else { '0' })
                    .collect();
                (name.to_string(), json!(flags))
            })
            .collect();
        json!({
            "file": clip_name(clip),
            "frames": bvh.frame_count(),
            "fps": clip.mapped.motion.fps(),
            "duration_s": clip.mapped.motion.duration(),
            "channels": bvh.channel_count(),
            "unit_cm": clip.mapped.unit,
            "joints": joints,
            "map": {
                "name": clip.mapped.map.name,
                "origin": Report::origin(clip),
                "points": map,
                "unmapped": clip.mapped.resolved.unmapped_joints(clip.mapped.motion.skeleton()),
                "not_rigid": (1..JOINT_COUNT).filter(|&c| !clip.mapped.resolved.rigid[c]).map(|c| JOINT_NAMES[c]).collect::<Vec<_>>(),
            },
            "body": {
                "bone_lengths_cm": (1..JOINT_COUNT).map(|c| (JOINT_NAMES[c].to_string(), json!(self.body.length(c)))).collect::<serde_json::Map<_, _>>(),
                "hip_height_cm": self.body.hip_height(),
                "ratios": BoneGroup::ALL.iter().map(|g| (g.name().to_string(), json!(ratios[*g as usize]))).collect::<serde_json::Map<_, _>>(),
            },
            "contacts": {
                "fps": 60,
                "order": CONTACT_NAMES,
                "flags": contacts,
            },
        })
    }
}

/// Frames per mark of the contact timeline (at 60 fps: 20 marks a second), and marks per row
/// (5 seconds), so that each step of a walk shows as its own run of marks.
const FRAMES_PER_MARK: usize = 3;
const MARKS_PER_ROW: usize = 100;

/// The four contact flags as rows of marks, `#` where the point is in contact for most of the
/// mark's frames, in blocks of five seconds.
fn contact_timeline(contacts: &[[bool; 4]]) -> String {
    let frames = contacts.len();
    let mut out = format!(
        "  contacts   at 60 fps, {frames} frames; one mark = {FRAMES_PER_MARK} frames, # = in contact\n"
    );
    for (k, name) in CONTACT_NAMES.iter().enumerate() {
        let share = contacts.iter().filter(|c| c[k]).count() as f64 / frames.max(1) as f64;
        let _ = writeln!(
            out,
            "    {name:<10} in contact {:>3.0}% of the time",
            100.0 * share
        );
    }
    let marks: Vec<[bool; 4]> = contacts
        .chunks(FRAMES_PER_MARK)
        .map(|chunk| {
            std::array::from_fn(|k| 2 * chunk.iter().filter(|c| c[k]).count() >= chunk.len())
        })
        .collect();
    for (row, block) in marks.chunks(MARKS_PER_ROW).enumerate() {
        let start = (row * MARKS_PER_ROW * FRAMES_PER_MARK) as f64 / 60.0;
        let _ = writeln!(out, "    from {start:.0} s");
        for (k, name) in CONTACT_NAMES.iter().enumerate() {
            let line: String = block.iter().map(|m| if m[k] { '#' } else { '.' }).collect();
            let _ = writeln!(out, "    {name:<10} {line}");
        }
    }
    out
}

fn clip_name(clip: &Clip) -> String {
    clip.path.display().to_string()
}

/// `6: Xposition Yposition Zposition Zrotation Xrotation Yrotation` in short: `pos xyz, rot zxy`.
fn channel_summary(channels: &[Channel]) -> String {
    let axes = |rotation: bool| -> String {
        channels
            .iter()
            .filter(|c| c.is_rotation() == rotation)
            .map(|c| ["x", "y", "z"][c.axis()])
            .collect()
    };
    let (position, rotation) = (axes(false), axes(true));
    match (position.is_empty(), rotation.is_empty()) {
        (true, true) => "no channels".to_string(),
        (true, false) => format!("rot {rotation}"),
        (false, true) => format!("pos {position}"),
        (false, false) => format!("pos {position}, rot {rotation}"),
    }
}
