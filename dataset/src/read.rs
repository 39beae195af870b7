//! Reading a dataset folder back, a row at a time: what `train` and `eval` consume.
//!
//! Only what is small per row stays in memory (the ratios, the split, the index into X: 25
//! bytes a row); X, Y and F are read from disk as rows are asked for, by positional reads, so
//! a dataset larger than memory trains, and several threads may read one dataset at once.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::npy::{self, Dtype, NpyRows};
use crate::{DatasetError, Moments};

/// A prepared dataset, as [`crate::DatasetWriter`] wrote it (or an older format: 2, with
/// every window whole; 1, with one X row per row), open for reading rows.
#[derive(Debug)]
pub struct Dataset {
    /// The folder it was read from.
    pub folder: PathBuf,
    /// Number of rows (window and body pairs).
    pub rows: usize,
    /// Frames per window.
    pub window: usize,
    /// Values per frame (69).
    pub channels: usize,
    /// Ratios, `rows x 5`.
    pub z: Vec<f32>,
    /// Whether each row belongs to the validation split.
    pub validation: Vec<bool>,
    /// Whether each row's clip was sent to validation by `prepare --hold-out` (a whole action
    /// never trained on), rather than by the random split; all false for datasets prepared
    /// before this was recorded.
    pub held_out: Vec<bool>,
    /// The clips the rows were cut from (the manifest's `windows[].clip`, a mirrored copy
    /// ending `#mirror`), each named once; empty for a manifest without the list.
    pub clip_names: Vec<String>,
    /// Per row, its clip in `clip_names` (empty with it).
    pub row_clip: Vec<u32>,
    /// Per row, its window of X (the source is the same for every body).
    pub x_index: Vec<u32>,
    /// Per row, the frames of real motion at the window's start (the rest repeat the last
    /// pose: a clip shorter than a window, padded).
    pub real_frames: Vec<u32>,
    /// Training-split mean of each X channel.
    pub x_mean: Vec<f32>,
    /// Training-split deviation of each X channel (floored).
    pub x_std: Vec<f32>,
    /// Training-split mean of each Y channel.
    pub y_mean: Vec<f32>,
    /// Training-split deviation of each Y channel (floored).
    pub y_std: Vec<f32>,
    /// The exact sums behind the statistics (X, Y), to pool several datasets; `None` for a
    /// dataset written before they were kept.
    pub moments: Option<(Moments, Moments)>,
    x: NpyRows,
    y: NpyRows,
    f: NpyRows,
}

/// What the reader takes from `manifest.json`: of the per-row `windows` list, each row's clip
/// and whether it was held out.
#[derive(Deserialize)]
struct ManifestHead {
    format: String,
    #[serde(default)]
    training_moments: Option<serde_json::Value>,
    #[serde(default)]
    windows: Vec<WindowHead>,
}

#[derive(Deserialize)]
struct WindowHead {
    #[serde(default)]
    clip: String,
    #[serde(default)]
    held_out: bool,
}

/// Each row's clip as an index into the clips named once.
fn clip_per_row(windows: &[WindowHead]) -> (Vec<String>, Vec<u32>) {
    let mut names: Vec<String> = Vec::new();
    let mut index: std::collections::HashMap<&str, u32> = std::collections::HashMap::new();
    let rows = windows
        .iter()
        .map(|w| {
            *index.entry(w.clip.as_str()).or_insert_with(|| {
                names.push(w.clip.clone());
                (names.len() - 1) as u32
            })
        })
        .collect();
    (names, rows)
}

fn bad(path: &Path, what: String) -> DatasetError {
    DatasetError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, what),
    }
}

fn whole<T>(
    path: &Path,
    dtype: Dtype,
    expected: &[usize],
    convert: impl Fn(&[u8]) -> T,
) -> Result<Vec<T>, DatasetError> {
    let (found, shape, bytes) = npy::read(path)?;
    if found != dtype || shape != expected {
        return Err(bad(
            path,
            format!("expected {dtype:?} {expected:?}, found {found:?} {shape:?}"),
        ));
    }
    Ok(bytes.chunks_exact(dtype.size()).map(convert).collect())
}

fn f32_le(b: &[u8]) -> f32 {
    f32::from_le_bytes(b.try_into().expect("4 bytes"))
}

fn u32_le(b: &[u8]) -> u32 {
    u32::from_le_bytes(b.try_into().expect("4 bytes"))
}

impl Dataset {
    /// The clip row `row` was cut from; `None` for a manifest without the per-row list.
    pub fn clip(&self, row: usize) -> Option<&str> {
        let index = *self.row_clip.get(row)?;
        Some(&self.clip_names[index as usize])
    }

    /// Opens a dataset folder: reads its manifest, statistics, ratios, split and index, and
    /// checks that the shapes of every file agree.
    pub fn open(folder: &Path) -> Result<Dataset, DatasetError> {
        let manifest_path = folder.join("manifest.json");
        let file = std::fs::File::open(&manifest_path).map_err(|source| DatasetError::Io {
            path: manifest_path.clone(),
            source,
        })?;
        let head: ManifestHead = serde_json::from_reader(std::io::BufReader::new(file))
            .map_err(|e| bad(&manifest_path, format!("not a dataset manifest: {e}")))?;
        // 1: an X row per row; 2: X once per window with X_index.npy; 3: real_frames.npy.
        let version = match head
            .format
            .strip_prefix("mocap-retarget dataset ")
            .and_then(|n| n.parse::<u32>().ok())
        {
            Some(v @ 1..=3) => v,
            _ => {
                return Err(bad(
                    &manifest_path,
                    format!(
                        "format \"{}\" is not one this version reads (1 to 3): prepare it again, or update",
                        head.format
                    ),
                ));
            }
        };
        let x = NpyRows::open(&folder.join("X.npy"))?;
        let y = NpyRows::open(&folder.join("Y.npy"))?;
        let f = NpyRows::open(&folder.join("F.npy"))?;
        let [rows, window, channels] = y.shape()[..] else {
            return Err(bad(
                &folder.join("Y.npy"),
                format!("expected 3 dimensions, found {:?}", y.shape()),
            ));
        };
        let windows = x.rows();
        for (file, array, dtype, shape) in [
            ("X.npy", &x, Dtype::F32, [windows, window, channels]),
            ("Y.npy", &y, Dtype::F32, [rows, window, channels]),
            ("F.npy", &f, Dtype::U8, [rows, window, 4]),
        ] {
            if array.dtype() != dtype || array.shape() != shape {
                return Err(bad(
                    &folder.join(file),
                    format!(
                        "expected {dtype:?} {shape:?}, found {:?} {:?}",
                        array.dtype(),
                        array.shape()
                    ),
                ));
            }
        }
        let index_path = folder.join("X_index.npy");
        let x_index = if version == 1 {
            if windows != rows {
                return Err(bad(
                    &folder.join("X.npy"),
                    format!("format 1 holds an X row per row: {windows} for {rows}"),
                ));
            }
            (0..rows as u32).collect()
        } else {
            let index = whole(&index_path, Dtype::U32, &[rows], u32_le)?;
            if let Some(bad_row) = index.iter().position(|&w| w as usize >= windows) {
                return Err(bad(
                    &index_path,
                    format!(
                        "row {bad_row} names window {}, of {windows}",
                        index[bad_row]
                    ),
                ));
            }
            index
        };
        let real_frames = if version >= 3 {
            let path = folder.join("real_frames.npy");
            let real = whole(&path, Dtype::U32, &[rows], u32_le)?;
            if let Some(bad_row) = real.iter().position(|&r| r == 0 || r as usize > window) {
                return Err(bad(
                    &path,
                    format!(
                        "row {bad_row} has {} real frames, not 1 to {window}",
                        real[bad_row]
                    ),
                ));
            }
            real
        } else {
            vec![window as u32; rows]
        };
        let moments = match &head.training_moments {
            Some(value) => {
                let read = |key: &str| {
                    Moments::from_json(&value[key])
                        .map_err(|e| bad(&manifest_path, format!("training_moments.{key}: {e}")))
                };
                Some((read("x")?, read("y")?))
            }
            None => None,
        };
        let stats = |name: &str| whole(&folder.join(name), Dtype::F32, &[channels], f32_le);
        let held_out: Vec<bool> = match head.windows.len() {
            0 => vec![false; rows],
            n if n == rows => head.windows.iter().map(|w| w.held_out).collect(),
            n => {
                return Err(bad(
                    &manifest_path,
                    format!("{n} entries in `windows` for {rows} rows"),
                ));
            }
        };
        let (clip_names, row_clip) = clip_per_row(&head.windows);
        Ok(Dataset {
            folder: folder.to_path_buf(),
            rows,
            window,
            channels,
            z: whole(&folder.join("Z.npy"), Dtype::F32, &[rows, 5], f32_le)?,
            validation: whole(&folder.join("split.npy"), Dtype::U8, &[rows], |b| b[0] == 1)?,
            held_out,
            clip_names,
            row_clip,
            x_index,
            real_frames,
            x_mean: stats("X_mean.npy")?,
            x_std: stats("X_std.npy")?,
            y_mean: stats("Y_mean.npy")?,
            y_std: stats("Y_std.npy")?,
            moments,
            x,
            y,
            f,
        })
    }

    /// Values per window (`window x channels`).
    pub fn window_len(&self) -> usize {
        self.window * self.channels
    }

    /// Row `row`'s source window X into `out` (`window x channels` values).
    pub fn read_x(&self, row: usize, out: &mut [f32]) -> Result<(), DatasetError> {
        self.x.read_f32_row(self.x_index[row] as usize, out)
    }

    /// Row `row`'s retargeted window Y into `out` (`window x channels` values).
    pub fn read_y(&self, row: usize, out: &mut [f32]) -> Result<(), DatasetError> {
        self.y.read_f32_row(row, out)
    }

    /// Row `row`'s contacts F into `out` (`window x 4`, 1 in contact).
    pub fn read_f(&self, row: usize, out: &mut [u8]) -> Result<(), DatasetError> {
        self.f.read_row(row, out)
    }

    /// Row `row`'s five ratios.
    pub fn ratios(&self, row: usize) -> &[f32] {
        &self.z[row * 5..row * 5 + 5]
    }
}

/// The standardization of a dataset's features: per channel, the training split's mean and
/// deviation (floored) of X and of Y.
#[derive(Clone, Debug, PartialEq)]
pub struct Statistics {
    /// Mean of each X channel.
    pub x_mean: Vec<f32>,
    /// Deviation of each X channel.
    pub x_std: Vec<f32>,
    /// Mean of each Y channel.
    pub y_mean: Vec<f32>,
    /// Deviation of each Y channel.
    pub y_std: Vec<f32>,
}

/// The training statistics of several datasets read as one: their exact sums pooled, so that
/// shards prepared apart give the statistics of one run over all their clips, to the bit.
/// One dataset gives its own.
pub fn pooled_statistics(datasets: &[Dataset]) -> Result<Statistics, DatasetError> {
    if let [one] = datasets {
        return Ok(Statistics {
            x_mean: one.x_mean.clone(),
            x_std: one.x_std.clone(),
            y_mean: one.y_mean.clone(),
            y_std: one.y_std.clone(),
        });
    }
    let mut pooled: Option<(Moments, Moments)> = None;
    for data in datasets {
        let Some((x, y)) = &data.moments else {
            return Err(bad(
                &data.folder.join("manifest.json"),
                "written before datasets kept their sums: prepare it again to read it with others"
                    .into(),
            ));
        };
        match &mut pooled {
            None => pooled = Some((x.clone(), y.clone())),
            Some((px, py)) => {
                if data.channels != datasets[0].channels || data.window != datasets[0].window {
                    return Err(bad(
                        &data.folder,
                        format!(
                            "windows of {} x {}, not {} x {} as {}",
                            data.window,
                            data.channels,
                            datasets[0].window,
                            datasets[0].channels,
                            datasets[0].folder.display()
                        ),
                    ));
                }
                px.merge(x);
                py.merge(y);
            }
        }
    }
    let (x, y) = pooled.ok_or_else(|| bad(Path::new("."), "no dataset".into()))?;
    let ((x_mean, x_std), (y_mean, y_std)) = (x.mean_and_deviation(), y.mean_and_deviation());
    Ok(Statistics {
        x_mean,
        x_std,
        y_mean,
        y_std,
    })
}
