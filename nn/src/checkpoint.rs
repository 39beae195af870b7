//! Checkpoints: one `.safetensors` file with the weights under their PyTorch names, Adam's
//! moments under `optimizer.exp_avg.<name>` / `optimizer.exp_avg_sq.<name>`, and JSON
//! metadata: `config` (the [`ModelConfig`]), `stats` (feature means and deviations),
//! `training` (the [`TrainingState`]) and `adam` (settings and step count).
//!
//! A PyTorch user loads the weights of a module with the same layer names with
//! `model.load_state_dict({k: v for k, v in load_file(path).items() if not k.startswith("optimizer.")})`
//! (`tools/python/mocap_torch.py` is that module, and reads and writes this format).

use crate::adam::{Adam, AdamConfig};
use crate::model::{Model, ModelConfig, Parameters};
use crate::safetensors::{self, SafetensorsError};
use crate::train::{Trainer, TrainingState};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Per-channel means and deviations the features were standardized with (SPEC.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureStats {
    /// Mean of each input channel.
    pub x_mean: Vec<f32>,
    /// Deviation of each input channel (floored).
    pub x_std: Vec<f32>,
    /// Mean of each output channel.
    pub y_mean: Vec<f32>,
    /// Deviation of each output channel (floored).
    pub y_std: Vec<f32>,
}

/// What a checkpoint holds. The optimizer and training state are absent in a weights-only file.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// The network.
    pub model: Model<f32>,
    /// The feature statistics the model was trained with.
    pub stats: Option<FeatureStats>,
    /// Adam and the run's position, to resume.
    pub training: Option<(Adam<f32>, TrainingState)>,
}

#[derive(Serialize, Deserialize)]
struct AdamMeta {
    config: AdamConfig,
    step: u64,
}

const FORMAT: &str = "mocap-nn checkpoint 1";

impl Checkpoint {
    /// Writes a training run's checkpoint straight from the trainer, atomically: no copy of
    /// its weights and moments (721 MB for the paper's model) is made to save them.
    pub fn save_trainer(
        trainer: &Trainer,
        stats: Option<&FeatureStats>,
        path: &Path,
    ) -> Result<(), SafetensorsError> {
        write(
            path,
            &trainer.model,
            stats,
            Some((&trainer.adam, &trainer.state)),
        )
    }

    /// Back to a trainer that continues exactly where the checkpoint was taken.
    pub fn into_trainer(self) -> Result<(Trainer, Option<FeatureStats>), String> {
        let (adam, state) = self
            .training
            .ok_or("the checkpoint holds weights only, no optimizer state to resume")?;
        Ok((Trainer::resume(self.model, adam, state), self.stats))
    }

    /// Writes the checkpoint atomically (a failed save leaves an older file at `path` whole).
    pub fn save(&self, path: &Path) -> Result<(), SafetensorsError> {
        let training = self.training.as_ref().map(|(adam, state)| (adam, state));
        write(path, &self.model, self.stats.as_ref(), training)
    }

    /// Reads a checkpoint written by [`Checkpoint::save`], checking names and shapes.
    pub fn load(path: &Path) -> Result<Checkpoint, SafetensorsError> {
        Checkpoint::load_inner(path, true)
    }

    /// Reads the weights and statistics only (`training` is `None`): what prediction needs,
    /// a third of the paper's checkpoint.
    pub fn load_weights(path: &Path) -> Result<Checkpoint, SafetensorsError> {
        Checkpoint::load_inner(path, false)
    }

    fn load_inner(path: &Path, with_optimizer: bool) -> Result<Checkpoint, SafetensorsError> {
        let bad = |what: String| SafetensorsError::Format {
            path: path.to_path_buf(),
            what,
        };
        let mut file = safetensors::read_some::<f32>(path, |name| {
            with_optimizer || !name.starts_with("optimizer.")
        })?;
        let meta = |key: &str| file.metadata.get(key).cloned();
        if meta("format").as_deref() != Some(FORMAT) {
            return Err(bad(format!(
                "not a checkpoint: metadata format is not {FORMAT:?}"
            )));
        }
        let config: ModelConfig = parse(&meta("config").ok_or_else(|| bad("no config".into()))?)
            .map_err(|e| bad(format!("config: {e}")))?;
        let stats = meta("stats")
            .map(|text| parse::<FeatureStats>(&text))
            .transpose()
            .map_err(|e| bad(format!("stats: {e}")))?;
        let training_meta = meta("training");
        let adam_meta = meta("adam");
        let layer_names: Vec<String> = config
            .layers()
            .iter()
            .flat_map(|l| [format!("{}.weight", l.name), format!("{}.bias", l.name)])
            .collect();
        let mut take = |name: &str| {
            file.take(name)
                .ok_or_else(|| bad(format!("no tensor {name}")))
        };
        let tensors = layer_names
            .iter()
            .map(|n| take(n))
            .collect::<Result<Vec<_>, _>>()?;
        let model = Model::from_params(config, Parameters::new(layer_names.clone(), tensors))
            .map_err(bad)?;
        let training = match (training_meta, adam_meta) {
            (Some(state), Some(adam)) if with_optimizer => {
                let state: TrainingState =
                    parse(&state).map_err(|e| bad(format!("training: {e}")))?;
                let adam_meta: AdamMeta = parse(&adam).map_err(|e| bad(format!("adam: {e}")))?;
                let mut moments = |kind: &str| {
                    layer_names
                        .iter()
                        .map(|n| take(&format!("optimizer.{kind}.{n}")))
                        .collect::<Result<Vec<_>, _>>()
                };
                let exp_avg = moments("exp_avg")?;
                let exp_avg_sq = moments("exp_avg_sq")?;
                Some((
                    Adam {
                        config: adam_meta.config,
                        step: adam_meta.step,
                        exp_avg,
                        exp_avg_sq,
                    },
                    state,
                ))
            }
            _ => None,
        };
        Ok(Checkpoint {
            model,
            stats,
            training,
        })
    }
}

/// The one writer of checkpoints, from borrowed parts.
fn write(
    path: &Path,
    model: &Model<f32>,
    stats: Option<&FeatureStats>,
    training: Option<(&Adam<f32>, &TrainingState)>,
) -> Result<(), SafetensorsError> {
    let params = &model.params;
    let mut names: Vec<String> = params.names().to_vec();
    let mut tensors: Vec<&ndarray::ArrayD<f32>> = params.tensors().iter().collect();
    let mut metadata = BTreeMap::new();
    metadata.insert("format".to_string(), FORMAT.to_string());
    metadata.insert("config".to_string(), json(&model.config));
    if let Some(stats) = stats {
        metadata.insert("stats".to_string(), json(stats));
    }
    if let Some((adam, state)) = training {
        for (kind, moments) in [("exp_avg", &adam.exp_avg), ("exp_avg_sq", &adam.exp_avg_sq)] {
            for (name, moment) in params.names().iter().zip(moments) {
                names.push(format!("optimizer.{kind}.{name}"));
                tensors.push(moment);
            }
        }
        metadata.insert("training".to_string(), json(state));
        metadata.insert(
            "adam".to_string(),
            json(&AdamMeta {
                config: adam.config,
                step: adam.step,
            }),
        );
    }
    let pairs: Vec<(&str, &ndarray::ArrayD<f32>)> =
        names.iter().map(String::as_str).zip(tensors).collect();
    safetensors::write(path, &pairs, &metadata)
}

fn json<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("JSON of plain values")
}

fn parse<T: for<'de> Deserialize<'de>>(text: &str) -> Result<T, serde_json::Error> {
    serde_json::from_str(text)
}
