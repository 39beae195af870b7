//! Writes the fuzz target's seed corpus: `cargo run -p mocap-io --example fuzz_seeds --
//! [FOLDER]` (default `mocap-io/fuzz/corpus/read_bvh`, which cargo-fuzz reads and git ignores).
//! Real rigs' headers are added when `MOCAP_DATA` names the motion-capture folder.
//! Then, from `mocap-io/`: `cargo +nightly fuzz run --sanitizer none read_bvh`.

#[path = "../fuzz/seeds.rs"]
mod seeds;

use std::path::PathBuf;

fn main() -> std::io::Result<()> {
    let folder = std::env::args_os().nth(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/read_bvh"),
        PathBuf::from,
    );
    let data = std::env::var_os("MOCAP_DATA").map(PathBuf::from);
    std::fs::create_dir_all(&folder)?;
    let seeds = seeds::seeds(data.as_deref());
    for (name, bytes) in &seeds {
        std::fs::write(folder.join(name), bytes)?;
    }
    println!("wrote {} seeds to {}", seeds.len(), folder.display());
    Ok(())
}
