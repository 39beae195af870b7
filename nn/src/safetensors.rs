//! The `.safetensors` format (Hugging Face): an 8-byte little-endian header length, a JSON
//! header naming each tensor's dtype, shape and byte range, then the raw little-endian data.
//! `safetensors.torch.load_file` and `safetensors.numpy.load_file` open what this writes.

use crate::scalar::Scalar;
use ndarray::{ArrayD, IxDyn};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// Why a file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum SafetensorsError {
    /// The file system failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// The bytes are not a safetensors file this crate can read.
    #[error("{path}: {what}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// Tensors by name with the file's `__metadata__` (string to string).
#[derive(Debug, Clone, PartialEq)]
pub struct TensorFile<T> {
    /// Tensors in the order of their data in the file.
    pub tensors: Vec<(String, ArrayD<T>)>,
    /// Free-form metadata.
    pub metadata: BTreeMap<String, String>,
}

impl<T: Scalar> TensorFile<T> {
    /// The tensor of this name.
    pub fn get(&self, name: &str) -> Option<&ArrayD<T>> {
        self.tensors.iter().find(|(n, _)| n == name).map(|(_, t)| t)
    }

    /// Takes the tensor of this name out.
    pub fn take(&mut self, name: &str) -> Option<ArrayD<T>> {
        let index = self.tensors.iter().position(|(n, _)| n == name)?;
        Some(self.tensors.remove(index).1)
    }
}

/// Writes tensors to `path` atomically: into a temporary file in the same folder, flushed to
/// disk, then renamed over `path`. An interrupted write leaves the previous file whole.
pub fn write<T: Scalar>(
    path: &Path,
    tensors: &[(&str, &ArrayD<T>)],
    metadata: &BTreeMap<String, String>,
) -> Result<(), SafetensorsError> {
    let io = |source| SafetensorsError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut header = serde_json::Map::new();
    if !metadata.is_empty() {
        header.insert(
            "__metadata__".into(),
            serde_json::to_value(metadata).expect("strings"),
        );
    }
    let mut offset = 0usize;
    for (name, tensor) in tensors {
        let bytes = tensor.len() * T::BYTES;
        header.insert(
            (*name).to_string(),
            serde_json::json!({
                "dtype": T::DTYPE,
                "shape": tensor.shape(),
                "data_offsets": [offset, offset + bytes],
            }),
        );
        offset += bytes;
    }
    let mut text = serde_json::to_string(&header).expect("JSON of plain values");
    // The data starts 8-byte aligned, as the format recommends.
    while (8 + text.len()) % 8 != 0 {
        text.push(' ');
    }
    let folder = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(folder).map_err(io)?;
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temporary = folder.join(format!(".{file_name}.partial-{}", std::process::id()));
    let result = (|| {
        let mut out = BufWriter::with_capacity(1 << 20, File::create(&temporary)?);
        out.write_all(&(text.len() as u64).to_le_bytes())?;
        out.write_all(text.as_bytes())?;
        let mut buffer = Vec::with_capacity(1 << 16);
        for (_, tensor) in tensors {
            for &value in tensor.iter() {
                value.put_le(&mut buffer);
                if buffer.len() >= 1 << 16 {
                    out.write_all(&buffer)?;
                    buffer.clear();
                }
            }
        }
        out.write_all(&buffer)?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&temporary, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result.map_err(io)
}

/// Reads every tensor of `path`; all must have the dtype `T` names.
pub fn read<T: Scalar>(path: &Path) -> Result<TensorFile<T>, SafetensorsError> {
    read_some(path, |_| true)
}

/// Reads the tensors of `path` whose names `wanted` accepts (the others are checked but not
/// converted: a model's weights without its optimizer state).
pub fn read_some<T: Scalar>(
    path: &Path,
    wanted: impl Fn(&str) -> bool,
) -> Result<TensorFile<T>, SafetensorsError> {
    let bad = |what: String| SafetensorsError::Format {
        path: path.to_path_buf(),
        what,
    };
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|source| SafetensorsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let header_length = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize)
        .ok_or_else(|| bad("shorter than the 8-byte header length".into()))?;
    let data_start = 8usize
        .checked_add(header_length)
        .filter(|&end| end <= bytes.len())
        .ok_or_else(|| {
            bad(format!(
                "not a .safetensors file: its first 8 bytes give a {header_length}-byte header, the file has {} bytes",
                bytes.len()
            ))
        })?;
    let header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..data_start])
            .map_err(|e| bad(format!("header is not a JSON object: {e}")))?;
    let data = &bytes[data_start..];
    let mut metadata = BTreeMap::new();
    let mut entries = Vec::new();
    for (name, entry) in header {
        if name == "__metadata__" {
            metadata = serde_json::from_value(entry)
                .map_err(|e| bad(format!("__metadata__ is not strings: {e}")))?;
            continue;
        }
        let dtype = entry["dtype"].as_str().unwrap_or("?");
        if dtype != T::DTYPE {
            return Err(bad(format!("{name}: dtype {dtype}, expected {}", T::DTYPE)));
        }
        let shape: Vec<usize> = serde_json::from_value(entry["shape"].clone())
            .map_err(|_| bad(format!("{name}: shape is not a list of sizes")))?;
        let [begin, end]: [usize; 2] = serde_json::from_value(entry["data_offsets"].clone())
            .map_err(|_| bad(format!("{name}: data_offsets is not two offsets")))?;
        let count = shape.iter().try_fold(1usize, |a, &b| a.checked_mul(b));
        if end < begin
            || end > data.len()
            || count.and_then(|c| c.checked_mul(T::BYTES)) != Some(end - begin)
        {
            return Err(bad(format!(
                "{name}: bytes {begin}..{end} do not hold shape {shape:?} within the {} data bytes",
                data.len()
            )));
        }
        if wanted(&name) {
            entries.push((begin, name, shape, end));
        }
    }
    entries.sort();
    let tensors = entries
        .into_iter()
        .map(|(begin, name, shape, end)| {
            let values = data[begin..end]
                .chunks_exact(T::BYTES)
                .map(T::get_le)
                .collect();
            let tensor = ArrayD::from_shape_vec(IxDyn(&shape), values).expect("size checked");
            (name, tensor)
        })
        .collect();
    Ok(TensorFile { tensors, metadata })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_names_shapes_values_and_metadata() {
        let folder = std::env::temp_dir().join(format!("mocap-nn-st-{}", std::process::id()));
        let path = folder.join("t.safetensors");
        let a = ArrayD::from_shape_fn(IxDyn(&[2, 3, 4]), |i| {
            (i[0] * 12 + i[1] * 4 + i[2]) as f32 - 7.5
        });
        let b = ArrayD::from_elem(IxDyn(&[5]), -0.0f32);
        let mut metadata = BTreeMap::new();
        metadata.insert("config".to_string(), "{\"frames\":16}".to_string());
        write(
            &path,
            &[("layer.weight", &a), ("layer.bias", &b)],
            &metadata,
        )
        .unwrap();
        let back = read::<f32>(&path).unwrap();
        assert_eq!(back.get("layer.weight"), Some(&a));
        assert_eq!(
            back.get("layer.bias")
                .unwrap()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>(),
            vec![(-0.0f32).to_bits(); 5]
        );
        assert_eq!(back.metadata, metadata);
        assert!(
            read::<f64>(&path).is_err(),
            "an F32 file is not read as F64"
        );
        // Truncated files are errors, not panics.
        let bytes = std::fs::read(&path).unwrap();
        for cut in [0, 7, 8, 20, bytes.len() - 1] {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            assert!(read::<f32>(&path).is_err(), "cut at {cut}");
        }
        std::fs::remove_dir_all(folder).unwrap();
    }
}
