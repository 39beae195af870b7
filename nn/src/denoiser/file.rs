//! The denoiser's `.safetensors` file: weights under their layer names, JSON metadata.

use super::{Denoiser, DenoiserConfig};
use crate::model::Parameters;
use crate::safetensors::{self, SafetensorsError};
use ndarray::ArrayD;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The `format` metadata of a denoiser's `.safetensors` file.
const DENOISER_FORMAT: &str = "mocap-nn denoiser 1";

#[derive(Serialize, Deserialize)]
struct Standardization {
    mean: Vec<f32>,
    std: Vec<f32>,
}

impl Denoiser<f32> {
    /// Writes the weights under their names (a PyTorch module with `linear` and `deep.i`
    /// `Conv1d` layers loads them) and JSON metadata: `format`, `config`, `stats` (the input's
    /// standardization) and `training` (what the caller says about the run), atomically.
    pub fn save(&self, path: &Path, training: &str) -> Result<(), SafetensorsError> {
        let mut metadata = BTreeMap::new();
        metadata.insert("format".to_string(), DENOISER_FORMAT.to_string());
        metadata.insert(
            "config".to_string(),
            serde_json::to_string(&self.config).expect("a config is JSON"),
        );
        metadata.insert(
            "stats".to_string(),
            serde_json::to_string(&Standardization {
                mean: self.mean.clone(),
                std: self.std.clone(),
            })
            .expect("numbers are JSON"),
        );
        metadata.insert("training".to_string(), training.to_string());
        let tensors: Vec<(&str, &ArrayD<f32>)> = self
            .params
            .names()
            .iter()
            .map(String::as_str)
            .zip(self.params.tensors())
            .collect();
        safetensors::write(path, &tensors, &metadata)
    }

    /// Reads a denoiser written by [`Denoiser::save`], checking its names and shapes; also
    /// returns its `training` metadata.
    pub fn load(path: &Path) -> Result<(Denoiser<f32>, String), SafetensorsError> {
        let bad = |what: String| SafetensorsError::Format {
            path: path.to_path_buf(),
            what,
        };
        let mut file = safetensors::read::<f32>(path)?;
        let metadata = std::mem::take(&mut file.metadata);
        let meta = |key: &str| metadata.get(key).cloned();
        if meta("format").as_deref() != Some(DENOISER_FORMAT) {
            return Err(bad(format!(
                "not a denoiser: metadata format is not {DENOISER_FORMAT:?}"
            )));
        }
        let config: DenoiserConfig =
            serde_json::from_str(&meta("config").ok_or_else(|| bad("no config".into()))?)
                .map_err(|e| bad(format!("config: {e}")))?;
        let stats: Standardization =
            serde_json::from_str(&meta("stats").ok_or_else(|| bad("no stats".into()))?)
                .map_err(|e| bad(format!("stats: {e}")))?;
        // A file lists its tensors by name; the model wants them in layer order.
        let mut names = Vec::new();
        let mut tensors = Vec::new();
        for (name, ..) in config.layers() {
            for part in ["weight", "bias"] {
                let name = format!("{name}.{part}");
                let tensor = file.take(&name).ok_or_else(|| bad(format!("no {name}")))?;
                names.push(name);
                tensors.push(tensor);
            }
        }
        if let Some((extra, _)) = file.tensors.first() {
            return Err(bad(format!("{extra} is not a layer of the denoiser")));
        }
        let model = Denoiser::from_params(
            config,
            Parameters::new(names, tensors),
            stats.mean,
            stats.std,
        )
        .map_err(bad)?;
        Ok((model, meta("training").unwrap_or_default()))
    }
}
