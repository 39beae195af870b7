//! Loading a clip with its joint map: the first step of every command.

use std::path::Path;

use anyhow::Context;
use mocap_io::Bvh;
use mocap_pipeline::{LoadedClip, MapOrigin};
use mocap_skeleton::{JointMap, MappedClip};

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

/// Reads the clip at `path` and maps it onto the canonical body through `map` (`--map`).
pub(crate) fn load_clip(path: &Path, map: &str) -> anyhow::Result<LoadedClip> {
    let (map, origin) = choose_map(map)?;
    let bvh = Bvh::read_file(path)?;
    let mapped = MappedClip::new(&bvh, map).with_context(|| path.display().to_string())?;
    Ok(LoadedClip {
        path: path.to_path_buf(),
        bvh,
        origin,
        mapped,
    })
}
