//! Reading a dataset folder back: what `train` and `eval` consume.

use std::path::{Path, PathBuf};

use crate::DatasetError;
use crate::npy::{self, Dtype};

/// A prepared dataset in memory, as [`crate::DatasetWriter`] wrote it. Arrays are row-major.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The folder it was read from.
    pub folder: PathBuf,
    /// Number of windows (rows).
    pub rows: usize,
    /// Frames per window.
    pub window: usize,
    /// Values per frame (69).
    pub channels: usize,
    /// Source features, `rows x window x channels`.
    pub x: Vec<f32>,
    /// Retargeted features, same shape.
    pub y: Vec<f32>,
    /// Ratios, `rows x 5`.
    pub z: Vec<f32>,
    /// Contacts, `rows x window x 4`.
    pub f: Vec<u8>,
    /// Whether each row belongs to the validation split.
    pub validation: Vec<bool>,
    /// Training-split mean of each X channel.
    pub x_mean: Vec<f32>,
    /// Training-split deviation of each X channel (floored).
    pub x_std: Vec<f32>,
    /// Training-split mean of each Y channel.
    pub y_mean: Vec<f32>,
    /// Training-split deviation of each Y channel (floored).
    pub y_std: Vec<f32>,
    /// `manifest.json`.
    pub manifest: serde_json::Value,
}

fn bad(path: &Path, what: String) -> DatasetError {
    DatasetError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, what),
    }
}

/// Streams the data into `out`, converting as it goes: no second copy of a large file.
fn read_values<T>(
    path: &Path,
    mut reader: impl std::io::Read,
    count: usize,
    size: usize,
    convert: impl Fn(&[u8]) -> T,
) -> Result<Vec<T>, DatasetError> {
    let mut out = Vec::with_capacity(count);
    let mut buffer = vec![0u8; (1 << 20) / size * size];
    while out.len() < count {
        let want = ((count - out.len()) * size).min(buffer.len());
        reader
            .read_exact(&mut buffer[..want])
            .map_err(|source| DatasetError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        out.extend(buffer[..want].chunks_exact(size).map(&convert));
    }
    Ok(out)
}

fn floats(path: &Path, expected: &[usize]) -> Result<Vec<f32>, DatasetError> {
    let (dtype, shape, reader) = npy::open(path)?;
    if dtype != Dtype::F32 || shape != expected {
        return Err(bad(
            path,
            format!("expected float32 {expected:?}, found {dtype:?} {shape:?}"),
        ));
    }
    read_values(path, reader, shape.iter().product(), 4, |b| {
        f32::from_le_bytes(b.try_into().expect("4 bytes"))
    })
}

fn bytes(path: &Path, expected: &[usize]) -> Result<Vec<u8>, DatasetError> {
    let (dtype, shape, reader) = npy::open(path)?;
    if dtype != Dtype::U8 || shape != expected {
        return Err(bad(
            path,
            format!("expected uint8 {expected:?}, found {dtype:?} {shape:?}"),
        ));
    }
    read_values(path, reader, shape.iter().product(), 1, |b| b[0])
}

impl Dataset {
    /// Reads every file of a dataset folder, checking that their shapes agree.
    pub fn read(folder: &Path) -> Result<Dataset, DatasetError> {
        let manifest_path = folder.join("manifest.json");
        let text = std::fs::read_to_string(&manifest_path).map_err(|source| DatasetError::Io {
            path: manifest_path.clone(),
            source,
        })?;
        let manifest: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| bad(&manifest_path, format!("not JSON: {e}")))?;
        let (_, x_shape, _) = npy::open(&folder.join("X.npy"))?;
        let [rows, window, channels] = x_shape[..] else {
            return Err(bad(
                &folder.join("X.npy"),
                format!("expected 3 dimensions, found {x_shape:?}"),
            ));
        };
        let x = floats(&folder.join("X.npy"), &[rows, window, channels])?;
        let y = floats(&folder.join("Y.npy"), &[rows, window, channels])?;
        let z = floats(&folder.join("Z.npy"), &[rows, 5])?;
        let f = bytes(&folder.join("F.npy"), &[rows, window, 4])?;
        let validation = bytes(&folder.join("split.npy"), &[rows])?
            .into_iter()
            .map(|b| b == 1)
            .collect();
        Ok(Dataset {
            folder: folder.to_path_buf(),
            rows,
            window,
            channels,
            x,
            y,
            z,
            f,
            validation,
            x_mean: floats(&folder.join("X_mean.npy"), &[channels])?,
            x_std: floats(&folder.join("X_std.npy"), &[channels])?,
            y_mean: floats(&folder.join("Y_mean.npy"), &[channels])?,
            y_std: floats(&folder.join("Y_std.npy"), &[channels])?,
            manifest,
        })
    }
}
