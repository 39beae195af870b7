//! Finding a collection's clips and preparing each: what `prepare` and `eval` walk.

use std::path::{Path, PathBuf};

use mocap_skeleton::{JointMap, MappedClip, mirror_positions};

use crate::DatasetError;
use crate::prepare::{ClipWindows, DatasetConfig, prepare_clip, prepare_positions};

/// Every `.bvh` file below `inputs` (files given themselves, folders searched to any depth),
/// sorted and without repeats, so a rerun sees the same list. A missing input is an error.
pub fn collect_clips(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, DatasetError> {
    let mut out = Vec::new();
    let listing = |dir: &Path| {
        let path = dir.to_path_buf();
        move |source| DatasetError::Io { path, source }
    };
    for input in inputs {
        if input.is_dir() {
            let mut pending = vec![input.clone()];
            while let Some(dir) = pending.pop() {
                for entry in std::fs::read_dir(&dir).map_err(listing(&dir))? {
                    let path = entry.map_err(listing(&dir))?.path();
                    if path.is_dir() {
                        pending.push(path);
                    } else if path
                        .extension()
                        .is_some_and(|e| e.eq_ignore_ascii_case("bvh"))
                    {
                        out.push(path);
                    }
                }
            }
        } else if input.exists() {
            out.push(input.clone());
        } else {
            return Err(DatasetError::Io {
                path: input.clone(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            });
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// The name a clip's split and shard are drawn from: its path below the input folder it was
/// found in (the file name for a file given itself), with `/` separators, so that the same
/// data mounted elsewhere splits and shards the same.
pub fn name_below_inputs(path: &Path, inputs: &[PathBuf]) -> String {
    let below = inputs
        .iter()
        .filter(|input| input.is_dir())
        .find_map(|input| path.strip_prefix(input).ok())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| path.file_name().map(PathBuf::from).unwrap_or_default());
    below
        .components()
        .map(|c| c.as_os_str().to_string_lossy())
        .collect::<Vec<_>>()
        .join("/")
}

/// One clip file prepared: the joint map used, its windows and, where asked, its mirror
/// image's (left and right exchanged).
#[derive(Debug, Clone)]
pub struct PreparedFile {
    /// The joint map's name.
    pub map: String,
    /// The clip's windows on every training body.
    pub windows: ClipWindows,
    /// The mirror image's, with `mirror`.
    pub mirrored: Option<ClipWindows>,
}

/// Reads the clip at `path` through `map` (its own guess where `None`) and prepares its
/// windows, and with `mirror` its mirror image's.
pub fn prepare_file(
    path: &Path,
    map: Option<&JointMap>,
    config: &DatasetConfig,
    mirror: bool,
) -> Result<PreparedFile, DatasetError> {
    let clip = MappedClip::read(path, map.cloned()).map_err(DatasetError::Map)?;
    let windows = prepare_clip(&clip.motion, &clip.map, config)?;
    let mirrored = mirror
        .then(|| prepare_positions(&mirror_positions(&clip.positions_60fps()), config))
        .transpose()?;
    Ok(PreparedFile {
        map: clip.map.name,
        windows,
        mirrored,
    })
}
