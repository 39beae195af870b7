//! Loading a clip with its joint map: the first step of every command.

use std::path::{Path, PathBuf};

use anyhow::Context;
use mocap_io::Bvh;
use mocap_skeleton::{JointMap, MappedClip};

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
    pub(crate) origin: MapOrigin,
    /// The motion (cm), its map and unit.
    pub(crate) mapped: MappedClip,
}

/// `--map`: a built-in name, a TOML file, or `guess` (`None`: each clip's own guess).
pub(crate) fn choose_map(map: &str) -> anyhow::Result<(Option<JointMap>, MapOrigin)> {
    if map == "guess" {
        return Ok((None, MapOrigin::Guessed));
    }
    if let Some(builtin) = JointMap::builtin(map) {
        return Ok((Some(builtin), MapOrigin::BuiltIn));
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
    Ok((Some(parsed), MapOrigin::File(path.to_path_buf())))
}

impl Clip {
    pub(crate) fn load(path: &Path, map: &str) -> anyhow::Result<Clip> {
        let (map, origin) = choose_map(map)?;
        let bvh = Bvh::read_file(path)?;
        let mapped = MappedClip::new(&bvh, map).with_context(|| path.display().to_string())?;
        Ok(Clip {
            path: path.to_path_buf(),
            bvh,
            origin,
            mapped,
        })
    }
}
