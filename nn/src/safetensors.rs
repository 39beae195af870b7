//! The `.safetensors` format (Hugging Face) through its reference implementation, the
//! `safetensors` crate (fuzzed, and what candle uses): tensors of one float type by name with
//! string metadata. `safetensors.torch.load_file` and `safetensors.numpy.load_file` open what
//! this writes. What this module adds: conversion to and from `ndarray`, a durable atomic
//! write (synced to disk before it replaces the old file), and errors that name the file.

use crate::scalar::Scalar;
use ndarray::{ArrayD, IxDyn};
use safetensors::tensor::{Dtype, SafeTensors, View};
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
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

/// The crate's type for a float of ours.
fn dtype_of<T: Scalar>() -> Dtype {
    match T::DTYPE {
        "F32" => Dtype::F32,
        "F64" => Dtype::F64,
        other => unreachable!("no scalar type {other}"),
    }
}

/// A tensor as the crate writes it: its shape and little-endian bytes.
struct Bytes<'a, T> {
    tensor: &'a ArrayD<T>,
}

impl<T: Scalar> View for Bytes<'_, T> {
    fn dtype(&self) -> Dtype {
        dtype_of::<T>()
    }

    fn shape(&self) -> &[usize] {
        self.tensor.shape()
    }

    fn data(&self) -> Cow<'_, [u8]> {
        // Borrowed where memory already holds the file's bytes: no second copy of the dense
        // layer's 236 MB while a checkpoint is written.
        match self.tensor.as_slice() {
            Some(values) if cfg!(target_endian = "little") => {
                Cow::Borrowed(bytemuck::cast_slice(values))
            }
            _ => {
                let mut bytes = Vec::with_capacity(self.data_len());
                for &value in self.tensor.iter() {
                    value.put_le(&mut bytes);
                }
                Cow::Owned(bytes)
            }
        }
    }

    fn data_len(&self) -> usize {
        self.tensor.len() * T::BYTES
    }
}

/// Writes tensors to `path` atomically: into a temporary file in the same folder, synced to
/// disk, then renamed over `path`. An interrupted write leaves the previous file whole. (The
/// crate renames its own temporary file into place but does not sync it, so a power cut
/// could leave an empty file behind its name.)
pub fn write<T: Scalar>(
    path: &Path,
    tensors: &[(&str, &ArrayD<T>)],
    metadata: &BTreeMap<String, String>,
) -> Result<(), SafetensorsError> {
    let io = |source| SafetensorsError::Io {
        path: path.to_path_buf(),
        source,
    };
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
    let info: Option<HashMap<String, String>> = (!metadata.is_empty()).then(|| {
        metadata
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    });
    let views = tensors
        .iter()
        .map(|(name, tensor)| ((*name).to_string(), Bytes { tensor }));
    let result = safetensors::tensor::serialize_to_file(views, info, &temporary)
        .map_err(|e| match e {
            safetensors::SafeTensorError::IoError(source) => io(source),
            other => SafetensorsError::Format {
                path: path.to_path_buf(),
                what: other.to_string(),
            },
        })
        .and_then(|()| {
            std::fs::File::open(&temporary)
                .and_then(|f| f.sync_all())
                .and_then(|()| std::fs::rename(&temporary, path))
                .map_err(io)
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result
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
    let bytes = std::fs::read(path).map_err(|source| SafetensorsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file = SafeTensors::deserialize(&bytes)
        .map_err(|e| bad(format!("not a .safetensors file this reads: {e}")))?;
    let (_, header) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| bad(format!("not a .safetensors file this reads: {e}")))?;
    let metadata: BTreeMap<String, String> = header
        .metadata()
        .iter()
        .flatten()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let expected = dtype_of::<T>();
    let mut tensors = Vec::new();
    // In the order of their data, as they were written.
    for name in header.offset_keys() {
        let view = file
            .tensor(&name)
            .map_err(|e| bad(format!("{name}: {e}")))?;
        if view.dtype() != expected {
            return Err(bad(format!(
                "{name}: dtype {:?}, expected {}",
                view.dtype(),
                T::DTYPE
            )));
        }
        if !wanted(&name) {
            continue;
        }
        let values = view.data().chunks_exact(T::BYTES).map(T::get_le).collect();
        let tensor = ArrayD::from_shape_vec(IxDyn(view.shape()), values)
            .map_err(|e| bad(format!("{name}: {e}")))?;
        tensors.push((name, tensor));
    }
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
