//! Clips to windows of features, and windows to a dataset folder a Python user can open.

use std::path::{Path, PathBuf};

use mocap_skeleton::{
    Body, FEATURE_COUNT, JOINT_COUNT, JointMap, Motion, Positions, Ratios, features, foot_contacts,
    symmetric_ratios,
};
use serde_json::json;

use crate::hash::{name_hash, splitmix64_finish};
use crate::npy::{Dtype, NpyWriter, write_f32};
use mocap_ik::fitting_ik;

use crate::{DatasetError, Moments, NORMALIZE_WEIGHTS, augment, leg_ik, normalize};

/// How clips become training data. Every choice is a field; [`DatasetConfig::paper`] is the
/// paper's.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetConfig {
    /// Frames per window (at 60 fps).
    pub window: usize,
    /// Frames between window starts.
    pub stride: usize,
    /// The fewest frames a clip needs. A clip shorter than a window but at least this long
    /// makes one window: its last pose held to the window's end, the held frames marked (in
    /// `real_frames.npy`) so that training and measures pass them over. `window` skips every
    /// shorter clip, as datasets of format 2 did.
    pub shortest: usize,
    /// The bodies each clip is retargeted to.
    pub ratios: Vec<Ratios>,
    /// Share of clips (not windows) held out for validation.
    pub validation_fraction: f64,
    /// Clips whose name contains one of these go to validation whatever the hash says: whole
    /// actions held out (Bandai names its clips `dataset-2_<action>_<style>_<n>`).
    pub hold_out: Vec<String>,
    /// Seeds the split.
    pub seed: u64,
    /// Procrustes and normalization IK weight of each canonical joint (`NORMALIZE_WEIGHTS`,
    /// the baseline retargeter's, by default).
    pub weights: [f64; JOINT_COUNT],
}

/// The 27 training bodies: arms, legs and spine each 0.8, 1.3 or 1.8 of the reference, left
/// equal to right (arms slowest, spine fastest).
pub fn training_ratios() -> Vec<Ratios> {
    let values = [0.8, 1.3, 1.8];
    let mut out = Vec::with_capacity(27);
    for arms in values {
        for legs in values {
            for spine in values {
                out.push(symmetric_ratios(arms, legs, spine));
            }
        }
    }
    out
}

impl DatasetConfig {
    /// The paper's: 240-frame windows (4 s at 60 fps), stride 120, the 27 training bodies,
    /// 10% of clips for validation, seed 0, every joint weighted 1. The paper does not say
    /// what it did with clips shorter than a window; these pad those of at least a second
    /// (60 frames): half of Bandai's clips, and nearly all of three of its ten actions.
    pub fn paper() -> DatasetConfig {
        DatasetConfig {
            window: 240,
            stride: 120,
            shortest: 60,
            ratios: training_ratios(),
            validation_fraction: 0.1,
            hold_out: Vec::new(),
            seed: 0,
            weights: NORMALIZE_WEIGHTS,
        }
    }
}

/// How IK did on one clip.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IkSummary {
    /// Frames solved (normalization and leg IK).
    pub solves: usize,
    /// Of which converged to the tolerance.
    pub converged: usize,
    /// The largest distance left between a point and its target (cm).
    pub worst: f64,
    /// The sum of the solves' weighted RMS residuals (cm), for their mean.
    pub residual_sum: f64,
}

impl IkSummary {
    fn add(&mut self, report: &mocap_ik::IkReport) {
        self.solves += 1;
        self.converged += usize::from(report.converged);
        self.worst = self.worst.max(report.max_error);
        self.residual_sum += report.residual;
    }

    /// The share of solves that converged (1 when there were none).
    pub fn converged_share(&self) -> f64 {
        if self.solves == 0 {
            1.0
        } else {
            self.converged as f64 / self.solves as f64
        }
    }

    /// The mean weighted RMS residual of a solve (cm).
    pub fn mean_residual(&self) -> f64 {
        if self.solves == 0 {
            0.0
        } else {
            self.residual_sum / self.solves as f64
        }
    }

    /// Both summaries together.
    pub fn merge(&mut self, other: &IkSummary) {
        self.solves += other.solves;
        self.converged += other.converged;
        self.worst = self.worst.max(other.worst);
        self.residual_sum += other.residual_sum;
    }
}

/// How well augmented feet held: horizontal steps of heel and toe between frames both in
/// contact, and how deep any went under the floor, over every body of a clip.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FootSummary {
    /// Contact steps measured.
    pub steps: usize,
    /// Of which moved more than 0.5 cm horizontally.
    pub steps_over_half_cm: usize,
    /// The largest horizontal contact step (cm).
    pub worst_step: f64,
    /// The deepest any heel or toe went under the floor (cm, 0 if none).
    pub deepest: f64,
    /// Frames whose hips' sink was counted ([`FootSummary::add_sinks`]).
    pub frames: usize,
    /// Of which the hips were lowered.
    pub sunk_frames: usize,
    /// The sinks added up (cm).
    pub sink_sum: f64,
    /// The largest sink (cm).
    pub deepest_sink: f64,
}

impl FootSummary {
    /// Measures one augmented motion against the contacts it was planted with.
    pub fn measure(positions: &[mocap_skeleton::Positions], contacts: &[[bool; 4]]) -> FootSummary {
        let mut out = FootSummary::default();
        for t in 0..positions.len() {
            for (k, &j) in mocap_skeleton::CONTACT_JOINTS.iter().enumerate() {
                out.deepest = out.deepest.max(-positions[t][j].y);
                if t + 1 < positions.len() && contacts[t][k] && contacts[t + 1][k] {
                    let step = positions[t + 1][j] - positions[t][j];
                    let horizontal = step.x.hypot(step.z);
                    out.steps += 1;
                    out.steps_over_half_cm += usize::from(horizontal > 0.5);
                    out.worst_step = out.worst_step.max(horizontal);
                }
            }
        }
        out
    }

    /// Counts how far the hips were lowered, frame by frame ([`crate::Augmented::hip_sinks`]).
    pub fn add_sinks(&mut self, sinks: &[f64]) {
        self.frames += sinks.len();
        for &sink in sinks.iter().filter(|&&s| s > 0.0) {
            self.sunk_frames += 1;
            self.sink_sum += sink;
            self.deepest_sink = self.deepest_sink.max(sink);
        }
    }

    /// The mean sink over the frames where the hips were lowered (cm, 0 if none were).
    pub fn mean_sink(&self) -> f64 {
        self.sink_sum / self.sunk_frames.max(1) as f64
    }

    /// Both summaries together.
    pub fn merge(&mut self, other: &FootSummary) {
        self.steps += other.steps;
        self.steps_over_half_cm += other.steps_over_half_cm;
        self.worst_step = self.worst_step.max(other.worst_step);
        self.deepest = self.deepest.max(other.deepest);
        self.frames += other.frames;
        self.sunk_frames += other.sunk_frames;
        self.sink_sum += other.sink_sum;
        self.deepest_sink = self.deepest_sink.max(other.deepest_sink);
    }
}

/// One clip's windows: the source features X (normalized), the retargeted Y of each body, the
/// source's contacts F.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipWindows {
    /// Frames of the clip at 60 fps; a clip shorter than a window was padded to one (`x`, `y`
    /// and `contacts` hold `window` frames, the last real pose held).
    pub frames: usize,
    /// First frame of each window.
    pub starts: Vec<usize>,
    /// Window length.
    pub window: usize,
    /// Features of the whole normalized clip, `frames x 69`.
    pub x: Vec<[f64; FEATURE_COUNT]>,
    /// Per body (in the config's order), features of the whole retargeted clip.
    pub y: Vec<Vec<[f64; FEATURE_COUNT]>>,
    /// Contacts of the normalized clip per frame.
    pub contacts: Vec<[bool; 4]>,
    /// The bodies.
    pub ratios: Vec<Ratios>,
    /// The Procrustes scale of normalization.
    pub alpha: f64,
    /// Normalization IK.
    pub normalization: IkSummary,
    /// Leg IK over all bodies.
    pub legs: IkSummary,
    /// Planted feet over all bodies.
    pub feet: FootSummary,
}

/// Normalizes one clip (a motion in cm, as read with its map's unit), retargets it to every
/// body of `config`, and cuts its windows.
pub fn prepare_clip(
    source: &Motion,
    map: &JointMap,
    config: &DatasetConfig,
) -> Result<ClipWindows, DatasetError> {
    let resolved = map.resolve(source.skeleton()).map_err(DatasetError::Map)?;
    let positions = resolved.motion_positions(&source.resample(60.0));
    prepare_positions(&positions, config)
}

/// [`prepare_clip`] from a clip's canonical joint positions at 60 fps (cm): for one changed
/// as positions, such as its mirror image ([`mocap_skeleton::mirror_positions`]).
pub fn prepare_positions(
    positions: &[Positions],
    config: &DatasetConfig,
) -> Result<ClipWindows, DatasetError> {
    let shortest = config.shortest.clamp(2, config.window);
    if positions.len() < shortest {
        return Err(DatasetError::TooShort {
            frames: positions.len(),
            needed: shortest,
        });
    }
    let frames = positions.len();
    // Held, the last pose is a body standing still: every bone keeps its length, velocities
    // are zero, and the network never learns from it (its frames are out of the loss).
    let padded: Vec<Positions>;
    let positions = if frames < config.window {
        padded = positions
            .iter()
            .chain(std::iter::repeat_n(
                &positions[frames - 1],
                config.window - frames,
            ))
            .copied()
            .collect();
        &padded[..]
    } else {
        positions
    };
    let reference = Body::reference();
    let normalized = normalize(positions, &reference, &config.weights, fitting_ik())?;
    let mut normalization = IkSummary::default();
    normalized.reports.iter().for_each(|r| normalization.add(r));
    let contacts = foot_contacts(&normalized.positions);
    let mut legs = IkSummary::default();
    let mut feet = FootSummary::default();
    let y = config
        .ratios
        .iter()
        .map(|ratios| {
            let augmented = augment(&normalized.motion, &contacts, &reference, ratios, leg_ik());
            augmented.leg_reports.iter().for_each(|(_, r)| legs.add(r));
            feet.merge(&FootSummary::measure(&augmented.positions, &contacts));
            feet.add_sinks(&augmented.hip_sinks);
            features(&augmented.positions)
        })
        .collect::<Vec<_>>();
    let x = features(&normalized.positions);
    let all_finite = x
        .iter()
        .chain(y.iter().flatten())
        .all(|f| f.iter().all(|v| v.is_finite()));
    if !all_finite {
        return Err(DatasetError::NotFinite("features"));
    }
    let starts = (0..=positions.len() - config.window)
        .step_by(config.stride.max(1))
        .collect();
    Ok(ClipWindows {
        frames,
        starts,
        window: config.window,
        x,
        y,
        contacts,
        ratios: config.ratios.clone(),
        alpha: normalized.alpha,
        normalization,
        legs,
        feet,
    })
}

/// Which of `shards` parts a clip belongs to, from a name that does not depend on where the
/// data is mounted (its path below the input folder): FNV-1a of the name, then splitmix64,
/// modulo `shards`. Stable across runs, machines and versions, so that the array jobs of a
/// batch scheduler each prepare a disjoint part (`prepare --shard I/N`).
///
/// # Panics
/// When `shards` is zero.
#[track_caller]
pub fn shard_of(name: &str, shards: usize) -> usize {
    assert!(shards > 0, "at least one shard");
    (mixed_hash(name, 0) % shards as u64) as usize
}

/// Whether a clip goes to validation: a seeded hash of its name, so the split depends on
/// neither the order nor the other clips, and never cuts a clip in two.
pub fn is_validation(name: &str, seed: u64, fraction: f64) -> bool {
    let unit = (mixed_hash(name, seed) >> 11) as f64 / (1u64 << 53) as f64;
    unit < fraction
}

/// [`name_hash`] mixed with a seed by splitmix64's finalizer, for decisions drawn from it.
fn mixed_hash(name: &str, seed: u64) -> u64 {
    splitmix64_finish(name_hash(name) ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// The dataset format [`DatasetWriter`] writes: 3 adds `real_frames.npy` (clips shorter than a
/// window padded to one); 2 stored X once per window with `X_index.npy`; 1 held one X row per
/// Y row. All three are read.
pub const FORMAT: &str = "mocap-retarget dataset 3";

/// What a finished dataset holds.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetSummary {
    /// The folder.
    pub folder: PathBuf,
    /// Rows (window x body pairs) in all.
    pub rows: usize,
    /// Of which in the validation split.
    pub validation_rows: usize,
    /// Clips written.
    pub clips: usize,
}

/// Writes a dataset folder as clips come: `X.npy` (float32, windows x window x 69: each
/// source window once, the same for every body), `X_index.npy` (uint32, per row the row of X
/// it takes), `Y.npy` (float32, rows x window x 69), `Z.npy` (rows x 5), `F.npy` (uint8, rows
/// x window x 4), `split.npy` (uint8, 1 = validation), `real_frames.npy` (uint32, per row the
/// frames of real motion at the window's start; the rest hold the last), the training
/// statistics (of real frames only) `X_mean.npy`,
/// `X_std.npy`, `Y_mean.npy`, `Y_std.npy` (69 each), and `manifest.json` (with the exact
/// sums the statistics come from, so that datasets read together pool them). Everything goes to a temporary folder beside the target,
/// renamed into place by [`DatasetWriter::finish`]: an interrupted run leaves no half dataset.
#[derive(Debug)]
pub struct DatasetWriter {
    folder: PathBuf,
    temporary: PathBuf,
    /// Removes the temporary folder if the writer is dropped unfinished.
    partial: Partial,
    config: DatasetConfig,
    x: NpyWriter,
    x_index: NpyWriter,
    x_windows: usize,
    y: NpyWriter,
    z: NpyWriter,
    f: NpyWriter,
    split: NpyWriter,
    real_frames: NpyWriter,
    x_moments: Moments,
    y_moments: Moments,
    windows: Vec<serde_json::Value>,
    clips: usize,
    validation_rows: usize,
}

impl DatasetWriter {
    /// Starts a dataset that will be `folder` once finished.
    pub fn create(folder: &Path, config: &DatasetConfig) -> Result<DatasetWriter, DatasetError> {
        let name = folder
            .file_name()
            .ok_or_else(|| DatasetError::Io {
                path: folder.to_path_buf(),
                source: std::io::Error::other("the output names no folder"),
            })?
            .to_string_lossy()
            .into_owned();
        let temporary = folder.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        let io = |source| DatasetError::Io {
            path: temporary.clone(),
            source,
        };
        // Leftovers of interrupted runs: into the same folder (the process that wrote them is
        // gone, or is a run this one is about to replace anyway), or into any other folder
        // here whose process no longer runs.
        if let Some(parent) = folder.parent().map(|p| {
            if p.as_os_str().is_empty() {
                Path::new(".")
            } else {
                p
            }
        }) {
            for entry in std::fs::read_dir(parent).into_iter().flatten().flatten() {
                let entry_name = entry.file_name().to_string_lossy().into_owned();
                if is_stale_partial(&entry_name, &name) {
                    std::fs::remove_dir_all(entry.path()).map_err(io)?;
                }
            }
        }
        std::fs::create_dir_all(&temporary).map_err(io)?;
        let partial = Partial::new(temporary.clone());
        let window = config.window;
        Ok(DatasetWriter {
            x: NpyWriter::create(
                &temporary.join("X.npy"),
                Dtype::F32,
                &[window, FEATURE_COUNT],
            )?,
            x_index: NpyWriter::create(&temporary.join("X_index.npy"), Dtype::U32, &[])?,
            x_windows: 0,
            y: NpyWriter::create(
                &temporary.join("Y.npy"),
                Dtype::F32,
                &[window, FEATURE_COUNT],
            )?,
            z: NpyWriter::create(&temporary.join("Z.npy"), Dtype::F32, &[5])?,
            f: NpyWriter::create(&temporary.join("F.npy"), Dtype::U8, &[window, 4])?,
            split: NpyWriter::create(&temporary.join("split.npy"), Dtype::U8, &[])?,
            real_frames: NpyWriter::create(&temporary.join("real_frames.npy"), Dtype::U32, &[])?,
            folder: folder.to_path_buf(),
            temporary,
            partial,
            config: config.clone(),
            x_moments: Moments::new(FEATURE_COUNT),
            y_moments: Moments::new(FEATURE_COUNT),
            windows: Vec::new(),
            clips: 0,
            validation_rows: 0,
        })
    }

    /// Appends a clip's windows (one row per window and body); `name` goes into the manifest
    /// and decides the split.
    pub fn add(&mut self, name: &str, clip: &ClipWindows) -> Result<(), DatasetError> {
        self.add_as(name, name, clip)
    }

    /// Appends a clip's windows under `name` (the manifest's), on the side of the split that
    /// `split_name` hashes to: a name that does not depend on where the data is mounted (the
    /// path below the input folder, as `prepare` gives it).
    pub fn add_as(
        &mut self,
        name: &str,
        split_name: &str,
        clip: &ClipWindows,
    ) -> Result<(), DatasetError> {
        let held_out = self
            .config
            .hold_out
            .iter()
            .any(|p| split_name.contains(p.as_str()));
        let validation = held_out
            || is_validation(
                split_name,
                self.config.seed,
                self.config.validation_fraction,
            );
        let window = clip.window;
        let mut row = Vec::with_capacity(window * FEATURE_COUNT);
        let mut flags = Vec::with_capacity(window * 4);
        for &start in &clip.starts {
            let frames = start..start + window;
            let real = clip.frames.saturating_sub(start).min(window);
            let real_frames = start..start + real;
            row.clear();
            row.extend(clip.x[frames.clone()].iter().flatten().map(|&v| v as f32));
            self.x.push_f32(&row)?;
            let x_row = u32::try_from(self.x_windows).map_err(|_| DatasetError::Io {
                path: self.temporary.join("X_index.npy"),
                source: std::io::Error::other("more than 2^32 windows: prepare shards"),
            })?;
            self.x_windows += 1;
            for (b, ratios) in clip.ratios.iter().enumerate() {
                self.x_index.push_u32(&[x_row])?;
                row.clear();
                row.extend(
                    clip.y[b][frames.clone()]
                        .iter()
                        .flatten()
                        .map(|&v| v as f32),
                );
                self.y.push_f32(&row)?;
                self.z.push_f32(&ratios.map(|r| r as f32))?;
                flags.clear();
                flags.extend(
                    clip.contacts[frames.clone()]
                        .iter()
                        .flatten()
                        .map(|&c| u8::from(c)),
                );
                self.f.push_u8(&flags)?;
                self.split.push_u8(&[u8::from(validation)])?;
                self.real_frames.push_u32(&[real as u32])?;
                if validation {
                    self.validation_rows += 1;
                } else {
                    clip.x[real_frames.clone()]
                        .iter()
                        .for_each(|f| self.x_moments.add(f));
                    clip.y[b][real_frames.clone()]
                        .iter()
                        .for_each(|f| self.y_moments.add(f));
                }
                self.windows.push(json!({
                    "clip": name,
                    "start": start,
                    "frames": real,
                    "held_out": held_out,
                    "ratios": ratios,
                    "split": if validation { "validation" } else { "training" },
                }));
            }
        }
        self.clips += 1;
        Ok(())
    }

    /// Clips added so far.
    pub fn clips(&self) -> usize {
        self.clips
    }

    /// Gives the dataset up: the temporary folder is removed and nothing is written (as when
    /// the writer is dropped unfinished, but saying whether the removal failed).
    pub fn abandon(self) -> Result<(), DatasetError> {
        let DatasetWriter {
            temporary,
            mut partial,
            x,
            x_index,
            y,
            z,
            f,
            split,
            real_frames,
            ..
        } = self;
        // The files close before their folder goes.
        drop((x, x_index, y, z, f, split, real_frames));
        partial.done();
        std::fs::remove_dir_all(&temporary).map_err(|source| DatasetError::Io {
            path: temporary,
            source,
        })
    }

    /// Writes the statistics and the manifest (with `extra` fields such as the joint map) and
    /// moves the dataset into place, replacing a previous one.
    pub fn finish(self, extra: serde_json::Value) -> Result<DatasetSummary, DatasetError> {
        let windows = self.x.finish()?;
        let rows = self.x_index.finish()?;
        self.y.finish()?;
        self.z.finish()?;
        self.f.finish()?;
        self.split.finish()?;
        self.real_frames.finish()?;
        let t = &self.temporary;
        let (x_mean, x_std) = self.x_moments.mean_and_deviation();
        let (y_mean, y_std) = self.y_moments.mean_and_deviation();
        write_f32(&t.join("X_mean.npy"), &[FEATURE_COUNT], &x_mean)?;
        write_f32(&t.join("X_std.npy"), &[FEATURE_COUNT], &x_std)?;
        write_f32(&t.join("Y_mean.npy"), &[FEATURE_COUNT], &y_mean)?;
        write_f32(&t.join("Y_std.npy"), &[FEATURE_COUNT], &y_std)?;
        let c = &self.config;
        let manifest = json!({
            "format": FORMAT,
            "code_version": env!("CARGO_PKG_VERSION"),
            "fps": 60,
            "window": c.window,
            "stride": c.stride,
            "shortest": c.shortest,
            "features": "SPEC.md: 22 points x 3 (reference point, 21 canonical joints; cm), root velocity x, z (cm/frame), yaw velocity (rad/frame)",
            "contacts": ["left heel", "left toe", "right heel", "right toe"],
            "ratio_order": ["right-arm", "left-arm", "right-leg", "left-leg", "spine"],
            "bodies": c.ratios,
            "validation_fraction": c.validation_fraction,
            "hold_out": c.hold_out,
            "seed": c.seed,
            "joint_weights": c.weights,
            "reference_bone_lengths_cm": Body::reference().lengths(),
            "rows": rows,
            "x_windows": windows,
            "x_index": "X_index.npy: per row of Y, Z, F and split, its row of X",
            "real_frames": "real_frames.npy: per row, the frames of real motion at the window's start; the rest hold the last pose, and are left out of the loss and the statistics",
            "training_moments": {
                "x": self.x_moments.to_json(),
                "y": self.y_moments.to_json(),
            },
            "validation_rows": self.validation_rows,
            "clips": self.clips,
            "run": extra,
            "windows": self.windows,
        });
        let text = serde_json::to_string_pretty(&manifest).expect("JSON of plain values");
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| DatasetError::Io { path, source }
        };
        std::fs::write(t.join("manifest.json"), text).map_err(io(t))?;
        let mut partial = self.partial;
        // Replace a previous dataset only once the new one is complete.
        if self.folder.exists() {
            let old = self.folder.with_file_name(format!(
                ".{}.old-{}",
                self.folder.file_name().expect("checked").to_string_lossy(),
                std::process::id()
            ));
            std::fs::rename(&self.folder, &old).map_err(io(&self.folder))?;
            std::fs::rename(t, &self.folder).map_err(io(&self.folder))?;
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        } else {
            std::fs::rename(t, &self.folder).map_err(io(&self.folder))?;
        }
        partial.done();
        Ok(DatasetSummary {
            folder: self.folder,
            rows,
            validation_rows: self.validation_rows,
            clips: self.clips,
        })
    }
}

/// The temporary folders this process's [`DatasetWriter`]s are filling: what
/// [`remove_partial_outputs`] removes when the process is told to stop.
static PARTIAL_FOLDERS: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Removes every temporary folder an unfinished [`DatasetWriter`] of this process holds: for a
/// program's signal handler (SIGINT, SIGTERM), which ends the process without running the
/// writers' own clean-up.
pub fn remove_partial_outputs() {
    let folders = match PARTIAL_FOLDERS.lock() {
        Ok(mut held) => std::mem::take(&mut *held),
        Err(poisoned) => std::mem::take(&mut *poisoned.into_inner()),
    };
    for folder in folders {
        // Nothing to report to: the process is stopping.
        let _ = std::fs::remove_dir_all(folder);
    }
}

/// A writer's temporary folder: registered while it is filled, removed if the writer is
/// dropped before [`Partial::done`].
#[derive(Debug)]
struct Partial {
    path: PathBuf,
    done: bool,
}

impl Partial {
    fn new(path: PathBuf) -> Partial {
        if let Ok(mut held) = PARTIAL_FOLDERS.lock() {
            held.push(path.clone());
        }
        Partial { path, done: false }
    }

    /// The folder was moved into place: nothing to remove.
    fn done(&mut self) {
        self.done = true;
    }
}

impl Drop for Partial {
    fn drop(&mut self) {
        if let Ok(mut held) = PARTIAL_FOLDERS.lock() {
            held.retain(|p| p != &self.path);
        }
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// Whether a folder named `entry` beside a dataset being written as `name` is what an
/// interrupted run left: `.NAME.partial-PID` or `.NAME.old-PID` of this very name, or of any
/// name where process PID no longer runs (known on Linux, by `/proc`; elsewhere only this
/// name's are removed).
fn is_stale_partial(entry: &str, name: &str) -> bool {
    let Some(rest) = entry.strip_prefix('.') else {
        return false;
    };
    let Some((left_by, pid)) = ["partial", "old"].iter().find_map(|kind| {
        let at = rest.rfind(&format!(".{kind}-"))?;
        Some((&rest[..at], &rest[at + kind.len() + 2..]))
    }) else {
        return false;
    };
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return false;
    }
    left_by == name || (Path::new("/proc/self").exists() && !Path::new("/proc").join(pid).exists())
}

#[cfg(test)]
mod partial_tests {
    use super::*;

    #[test]
    fn what_interrupted_runs_left_is_told_from_what_running_ones_hold() {
        let this = std::process::id();
        // This name's leftovers, whoever left them.
        assert!(is_stale_partial(
            &format!(".bandai.partial-{this}"),
            "bandai"
        ));
        assert!(is_stale_partial(".bandai.old-12", "bandai"));
        // Another name's: only where its process is gone (no process has a pid near u32::MAX).
        assert!(!is_stale_partial(&format!(".cmu.partial-{this}"), "bandai"));
        if Path::new("/proc/self").exists() {
            assert!(is_stale_partial(".cmu.partial-4294967290", "bandai"));
        }
        // Not what a writer makes.
        for other in [
            "bandai",
            ".bandai",
            ".bandai.partial-",
            ".bandai.partial-12x",
            "x.partial-1",
        ] {
            assert!(!is_stale_partial(other, "bandai"), "{other}");
        }
    }

    #[test]
    fn an_unfinished_writer_leaves_nothing_and_a_signal_handler_can_clear_a_live_one() {
        let dir = std::env::temp_dir().join(format!("mocap-partial-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let config = DatasetConfig::paper();
        let partial = |name: &str| dir.join(format!(".{name}.partial-{}", std::process::id()));
        // Dropped before finish (an error on the way): its folder goes with it.
        let writer = DatasetWriter::create(&dir.join("dropped"), &config).unwrap();
        assert!(partial("dropped").is_dir());
        drop(writer);
        assert!(!partial("dropped").exists());
        // Held by a live writer, as when a signal arrives: the handler's call removes it.
        let writer = DatasetWriter::create(&dir.join("live"), &config).unwrap();
        assert!(partial("live").is_dir());
        remove_partial_outputs();
        assert!(!partial("live").exists());
        drop(writer);
        // A stale folder of another name whose process is gone is removed by the next run.
        let stale = dir.join(".other.partial-4294967290");
        std::fs::create_dir_all(&stale).unwrap();
        let writer = DatasetWriter::create(&dir.join("next"), &config).unwrap();
        if Path::new("/proc/self").exists() {
            assert!(!stale.exists());
        }
        drop(writer);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
