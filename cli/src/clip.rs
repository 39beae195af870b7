//! Loading a clip with its joint map: the first step of every command.

use std::path::{Path, PathBuf};

use anyhow::Context;
use mocap_io::Bvh;
use mocap_skeleton::{JointMap, Motion, Positions, ResolvedMap, Skeleton};

/// How the joint map was chosen, for messages.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum MapOrigin {
    /// Named on the command line (`--map cmu`).
    BuiltIn,
    /// Read from a TOML file.
    File(PathBuf),
    /// Guessed: a built-in map that fits, or read from the joint names.
    Guessed,
}

/// A clip read and placed on the canonical body.
#[derive(Debug)]
pub(crate) struct Clip {
    /// The file, as the user named it.
    pub(crate) path: PathBuf,
    pub(crate) bvh: Bvh,
    pub(crate) map: JointMap,
    pub(crate) origin: MapOrigin,
    /// Centimetres per file unit.
    pub(crate) unit: f64,
    /// The motion in cm at the file's frame rate.
    pub(crate) motion: Motion,
    pub(crate) resolved: ResolvedMap,
}

/// `--map`: a built-in name, `guess`, or a TOML file.
pub(crate) fn choose_map(map: &str, skeleton: &Skeleton) -> anyhow::Result<(JointMap, MapOrigin)> {
    if map == "guess" {
        let guessed = JointMap::guess(skeleton)?;
        return Ok((guessed, MapOrigin::Guessed));
    }
    if let Some(builtin) = JointMap::builtin(map) {
        return Ok((builtin, MapOrigin::BuiltIn));
    }
    let path = Path::new(map);
    if !path.exists() {
        anyhow::bail!(
            "--map {map}: no such built-in map or file (built-in: {}, or `guess`)",
            JointMap::builtin_names().collect::<Vec<_>>().join(", ")
        );
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {map}"))?;
    let parsed = JointMap::from_toml(&text, map)?;
    Ok((parsed, MapOrigin::File(path.to_path_buf())))
}

impl Clip {
    pub(crate) fn load(path: &Path, map: &str) -> anyhow::Result<Clip> {
        let bvh = Bvh::read_file(path)?;
        let file_skeleton =
            Skeleton::from_bvh(&bvh, 1.0).with_context(|| path.display().to_string())?;
        let (map, origin) =
            choose_map(map, &file_skeleton).with_context(|| path.display().to_string())?;
        let unit = map.unit_for(&file_skeleton);
        let motion = Motion::from_bvh(&bvh, unit).with_context(|| path.display().to_string())?;
        let resolved = map
            .resolve(motion.skeleton())
            .with_context(|| path.display().to_string())?;
        Ok(Clip {
            path: path.to_path_buf(),
            bvh,
            map,
            origin,
            unit,
            motion,
            resolved,
        })
    }

    /// Canonical joint positions (cm) at the pipeline's 60 fps.
    pub(crate) fn canonical_positions_60fps(&self) -> Vec<Positions> {
        self.resolved.motion_positions(&self.motion.resample(60.0))
    }
}
