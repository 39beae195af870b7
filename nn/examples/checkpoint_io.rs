//! Times saving and loading a checkpoint of the paper's network with Adam's state (60 M
//! parameters, 720 MB): `cargo run --release -p mocap-nn --example checkpoint_io [FOLDER]`.

use std::time::Instant;

use mocap_nn::{AdamConfig, Checkpoint, LossWeights, Model, ModelConfig, Trainer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let folder = std::env::args_os().nth(1).map_or_else(
        || std::env::temp_dir().join("mocap-checkpoint-io"),
        Into::into,
    );
    std::fs::create_dir_all(&folder)?;
    let path = std::path::Path::new(&folder).join("paper.safetensors");
    let trainer = Trainer::new(
        Model::new(ModelConfig::paper(), 0),
        AdamConfig::default(),
        0,
        32,
        LossWeights::default(),
    );
    for run in 1..=3 {
        let start = Instant::now();
        Checkpoint::save_trainer(&trainer, None, &path)?;
        let saved = start.elapsed().as_secs_f64();
        let start = Instant::now();
        let loaded = Checkpoint::load(&path)?;
        let read = start.elapsed().as_secs_f64();
        let megabytes = std::fs::metadata(&path)?.len() as f64 / 1e6;
        println!(
            "run {run}: {megabytes:.0} MB saved in {saved:.2} s, loaded in {read:.2} s ({} tensors)",
            loaded.model.params.tensors().len()
        );
    }
    std::fs::remove_dir_all(&folder)?;
    Ok(())
}
