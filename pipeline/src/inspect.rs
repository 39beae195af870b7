//! What `mocap inspect` says of a clip: its file, frames and jumps, the joint map used and how
//! it was chosen, the body's bone ratios, the capture's noise (and the pipeline's verdict on
//! it), its floor and foot contacts; or, for a rig no map fits, what the guess found.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use mocap_dataset::capture_floor;
use mocap_dataset::filter::position_noise;
use mocap_dataset::retarget_positions_onto;
use mocap_io::{Bvh, Channel};
use mocap_skeleton::nalgebra::{UnitQuaternion, Vector3};
use mocap_skeleton::{
    Body, BoneGroup, CONTACT_NAMES, JOINT_COUNT, JOINT_NAMES, JointMap, MapDraft, MappedClip,
    Motion, Pose, Skeleton, foot_contacts,
};
use serde_json::json;

use crate::config::NoiseRule;
use crate::noise::SourceNoise;

/// How a clip's joint map was chosen, for messages.
#[derive(Debug, Clone, PartialEq)]
pub enum MapOrigin {
    /// Named by the user (`--map cmu`).
    BuiltIn,
    /// Read from a TOML file.
    File(PathBuf),
    /// Guessed: a built-in map that fits, or read from the joint names or the structure.
    Guessed,
}

/// A clip read and placed on the canonical body.
#[derive(Debug)]
pub struct LoadedClip {
    /// The file, as the user named it.
    pub path: PathBuf,
    /// The file read.
    pub bvh: Bvh,
    /// How its map was chosen.
    pub origin: MapOrigin,
    /// The motion (cm), its map and unit.
    pub mapped: MappedClip,
}

/// World positions in the file's own units and frame rate, joints by their names.
pub fn positions_csv(motion: &Motion) -> String {
    let names = motion.skeleton().names();
    let mut out = String::with_capacity(64 * names.len() * motion.frame_count() + 32);
    out.push_str("frame,joint,x,y,z\n");
    for (frame, positions) in motion.world_positions().iter().enumerate() {
        for (name, p) in names.iter().zip(positions) {
            let _ = writeln!(out, "{frame},{},{},{},{}", csv_field(name), p.x, p.y, p.z);
        }
    }
    out
}

/// Quotes a name that holds a comma or a quote (RFC 4180).
fn csv_field(name: &str) -> String {
    if name.contains([',', '"', '\n']) {
        format!("\"{}\"", name.replace('"', "\"\""))
    } else {
        name.to_string()
    }
}

/// A pose held as owned vectors (world positions, world rotations), as `Motion::pose` gives it.
pub type OwnedPose = (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>);

/// A pose held as owned vectors, lent as the slices the guess takes.
pub fn pose_of(pose: &Option<OwnedPose>) -> Option<Pose<'_>> {
    pose.as_ref().map(|(p, r)| (p.as_slice(), r.as_slice()))
}

/// What `inspect` computes once about a mapped clip and shows as text or JSON.
#[derive(Debug)]
pub struct ClipReport {
    body: Body,
    contacts: Vec<[bool; 4]>,
    /// White noise (cm per coordinate) on the mapped joints ([`position_noise`]).
    noise: f64,
    /// The pipeline's reading of the source's noise (its one rule, [`NoiseRule`]), on the clip
    /// normalized onto the reference body; `None` where the clip cannot be normalized.
    source_noise: Option<SourceNoise>,
    /// The clip's floor (cm, in its own heights; [`capture_floor`]).
    floor: f64,
    /// The guess's reading of the rig, when the map is the guess (not a built-in or a file).
    guess: Option<MapDraft>,
}

impl ClipReport {
    /// The report of `clip`; `file_skeleton` and `pose` (its first frame's, in file units) are
    /// what the guess reads where the map is the guess.
    pub fn new(clip: &LoadedClip, file_skeleton: &Skeleton, pose: Option<Pose<'_>>) -> ClipReport {
        let positions = clip.mapped.positions_60fps();
        let guess = (clip.mapped.map.name == "guess").then(|| JointMap::draft(file_skeleton, pose));
        ClipReport {
            body: Body::measure_median(&positions),
            contacts: foot_contacts(&positions),
            noise: position_noise(&positions),
            source_noise: retarget_positions_onto(&positions, &Body::reference())
                .ok()
                .map(|baseline| NoiseRule::default().assess(&baseline)),
            floor: capture_floor(&positions),
            guess,
        }
    }

    /// How the guess made the points the rig has no joint for (empty for other maps).
    fn virtual_points(&self) -> &[String] {
        self.guess.as_ref().map_or(&[], |g| &g.virtual_points)
    }

    fn origin(&self, clip: &LoadedClip) -> String {
        match (&clip.origin, &self.guess) {
            (MapOrigin::BuiltIn, _) => "built-in".to_string(),
            (MapOrigin::File(path), _) => format!("from {}", path.display()),
            (MapOrigin::Guessed, Some(guess)) if guess.by_structure => {
                "guessed from the rig's structure: its joint names do not say".to_string()
            }
            (MapOrigin::Guessed, Some(_)) => "guessed from the joint names".to_string(),
            (MapOrigin::Guessed, None) => "built-in, chosen because it fits".to_string(),
        }
    }

    /// The report as text, for a person.
    pub fn text(&self, clip: &LoadedClip) -> String {
        let bvh = &clip.bvh;
        let motion = &clip.mapped.motion;
        let mut out = String::new();
        let _ = writeln!(out, "{}", clip_name(clip));
        out.push_str(&frames_line(bvh, motion));
        out.push_str(&jumps_line(motion));
        let _ = writeln!(out, "  units      {} cm per file unit", clip.mapped.unit);
        let skeleton = motion.skeleton();
        out.push_str(&hierarchy_text(bvh, skeleton));
        let _ = writeln!(
            out,
            "  joint map  {} ({})",
            clip.mapped.map.name,
            self.origin(clip)
        );
        for (i, point) in clip.mapped.resolved.points.iter().enumerate() {
            let _ = writeln!(out, "    {:<13} <- {}", JOINT_NAMES[i], point.source);
        }
        if !self.virtual_points().is_empty() {
            out.push_str("    virtual points (the rig has no joint there):\n");
            for how in self.virtual_points() {
                let _ = writeln!(out, "      {how}");
            }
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
        let verdict = match &self.source_noise {
            Some(n) if n.is_noisy() => format!(
                "; noisy, which `retarget --denoiser` or `--low-pass 6` clean (the pipeline's rule, on the hips as normalized: white {:.3} cm, 8 to 15 Hz {:.3} cm)",
                n.white_cm, n.band_cm
            ),
            Some(n) => format!(
                "; clean (the pipeline's rule, on the hips as normalized: white {:.3} cm, 8 to 15 Hz {:.3} cm)",
                n.white_cm, n.band_cm
            ),
            None => "; too short to normalize, so the pipeline's rule cannot read it".to_string(),
        };
        let _ = writeln!(
            out,
            "  capture    white noise about {:.2} cm a coordinate on the joints{verdict}; floor at {:.2} cm",
            self.noise, self.floor
        );
        out.push_str(&contact_timeline(&self.contacts));
        out
    }

    /// The report as JSON, for a program.
    pub fn json(&self, clip: &LoadedClip) -> serde_json::Value {
        let bvh = &clip.bvh;
        let joints = joints_json(bvh);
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
            "jumps": jumps_json(&clip.mapped.motion),
            "channels": bvh.channel_count(),
            "unit_cm": clip.mapped.unit,
            "joints": joints,
            "map": {
                "name": clip.mapped.map.name,
                "origin": self.origin(clip),
                "points": map,
                "unmapped": clip.mapped.resolved.unmapped_joints(clip.mapped.motion.skeleton()),
                "virtual": self.virtual_points(),
                "not_rigid": (1..JOINT_COUNT).filter(|&c| !clip.mapped.resolved.rigid[c]).map(|c| JOINT_NAMES[c]).collect::<Vec<_>>(),
            },
            "body": {
                "bone_lengths_cm": (1..JOINT_COUNT).map(|c| (JOINT_NAMES[c].to_string(), json!(self.body.length(c)))).collect::<serde_json::Map<_, _>>(),
                "hip_height_cm": self.body.hip_height(),
                "ratios": BoneGroup::ALL.iter().map(|g| (g.name().to_string(), json!(ratios[*g as usize]))).collect::<serde_json::Map<_, _>>(),
            },
            "capture": {
                "noise_cm_per_coordinate": self.noise,
                "noisy": self.source_noise.map(|n| n.is_noisy()),
                "source_noise": self.source_noise,
                "floor_cm": self.floor,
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

/// Frames, rate, duration, joints and channels: the report's second line.
fn frames_line(bvh: &Bvh, motion: &Motion) -> String {
    format!(
        "  frames     {} at {} fps ({:.2} s), {} joints, {} channels\n",
        bvh.frame_count(),
        motion.fps(),
        motion.duration(),
        bvh.joints().len(),
        bvh.channel_count()
    )
}

/// The clip's jumps ([`Motion::jumps`]) as a line of the text report, each frame with the
/// joints that jump there; nothing where there are none. Frames are numbered from 0, as in
/// `--positions`.
fn jumps_line(motion: &Motion) -> String {
    let jumps = named_jumps(motion);
    if jumps.is_empty() {
        return String::new();
    }
    let shown: Vec<String> = jumps
        .iter()
        .take(8)
        .map(|(frame, joints)| format!("{frame} ({})", joints.join(", ")))
        .collect();
    let more = if jumps.len() > 8 { ", ..." } else { "" };
    format!(
        "  jumps      {} at frame {}{more}: a joint turns over {:.0} degrees from the frame before (a cut between takes, or a joint flipping in the capture); resampling holds the nearer frame across each\n",
        jumps.len(),
        shown.join(", "),
        mocap_skeleton::JUMP_TURN_RADIANS.to_degrees()
    )
}

/// The jumps ([`Motion::jumps`]) for the JSON report: frame (from 0) and joint names.
fn jumps_json(motion: &Motion) -> serde_json::Value {
    named_jumps(motion)
        .into_iter()
        .map(|(frame, joints)| json!({ "frame": frame, "joints": joints }))
        .collect()
}

/// [`Motion::jumps`] with each joint by its name.
fn named_jumps(motion: &Motion) -> Vec<(usize, Vec<&str>)> {
    let names = motion.skeleton().names();
    motion
        .jumps()
        .into_iter()
        .map(|(frame, joints)| (frame, joints.iter().map(|&j| names[j].as_str()).collect()))
        .collect()
}

/// The joint tree, indented by depth, with each joint's channels.
fn hierarchy_text(bvh: &Bvh, skeleton: &Skeleton) -> String {
    let mut out = String::from("  hierarchy\n");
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
    out
}

fn joints_json(bvh: &Bvh) -> Vec<serde_json::Value> {
    bvh.joints()
        .iter()
        .map(|j| {
            json!({
                "name": j.name,
                "parent": j.parent.map(|p| bvh.joints()[p].name.clone()),
                "channels": j.channels.iter().map(|c| c.name()).collect::<Vec<_>>(),
                "end_site": j.end_site,
            })
        })
        .collect()
}

/// A rig that does not map onto the canonical body: what the file is, and in place of the map
/// what the guess found, what is missing and how to write a map.
#[derive(Debug)]
pub struct UnmappedReport<'a> {
    /// The file, as the user named it.
    pub path: &'a Path,
    /// The file read.
    pub bvh: &'a Bvh,
    /// The motion in file units.
    pub motion: &'a Motion,
    /// What the guess found.
    pub draft: MapDraft,
    /// Why the map failed.
    pub error: String,
}

impl UnmappedReport<'_> {
    /// The report as text.
    pub fn text(&self) -> String {
        let (bvh, motion) = (self.bvh, self.motion);
        let mut out = String::new();
        let _ = writeln!(out, "{}", self.path.display());
        out.push_str(&frames_line(bvh, motion));
        out.push_str(&jumps_line(motion));
        match self.draft.unit {
            Some(cm) => {
                let _ = writeln!(
                    out,
                    "  units      {cm} cm per file unit (guessed from a leg)"
                );
            }
            None => out.push_str("  units      not known (no leg found to measure)\n"),
        }
        out.push_str(&hierarchy_text(bvh, motion.skeleton()));
        out.push_str("  joint map  none (the error below says why)\n");
        out.push_str("    what the joint names and structure give:\n");
        for (i, points) in self.draft.points.iter().enumerate() {
            match points.first() {
                Some(point) => {
                    let _ = writeln!(out, "      {:<13} <- {point}", JOINT_NAMES[i]);
                }
                None => {
                    let _ = writeln!(out, "      {:<13} <- not found", JOINT_NAMES[i]);
                }
            }
        }
        for problem in &self.draft.problems {
            let _ = writeln!(out, "    missing: {problem}");
        }
        for how in &self.draft.virtual_points {
            let _ = writeln!(out, "    virtual: {how}");
        }
        let _ = writeln!(
            out,
            "  to map it  mocap inspect {} --print-map > my-rig.toml, replace each `# TODO` line \
             with the rig's joint for it (a joint name, {{ end_site = \"joint\" }}, or \
             {{ joint = \"joint\", offset = [x, y, z] }} in cm), then pass --map my-rig.toml",
            self.path.display()
        );
        out
    }

    /// The report as JSON.
    pub fn json(&self) -> serde_json::Value {
        let found: serde_json::Map<String, serde_json::Value> = self
            .draft
            .points
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                p.first()
                    .map(|p| (JOINT_NAMES[i].to_string(), json!(p.to_string())))
            })
            .collect();
        let missing: Vec<&str> = (0..JOINT_COUNT)
            .filter(|&i| self.draft.points[i].is_empty())
            .map(|i| JOINT_NAMES[i])
            .collect();
        json!({
            "file": self.path.display().to_string(),
            "frames": self.bvh.frame_count(),
            "fps": self.motion.fps(),
            "duration_s": self.motion.duration(),
            "jumps": jumps_json(self.motion),
            "channels": self.bvh.channel_count(),
            "unit_cm": self.draft.unit,
            "joints": joints_json(self.bvh),
            "map": null,
            "map_error": self.error,
            "draft": {
                "found": found,
                "missing": missing,
                "problems": self.draft.problems,
                "virtual": self.draft.virtual_points,
            },
        })
    }
}

fn clip_name(clip: &LoadedClip) -> String {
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
