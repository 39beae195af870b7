//! Retargets a clip with a trained model from Rust, as `mocap retarget --model` does:
//!
//! ```text
//! cargo run --release -p mocap-pipeline --example retarget_with_model -- \
//!     clip.bvh model.safetensors out.bvh [ARMS LEGS SPINE]
//! ```
//!
//! The body's ratios default to arms 0.8, legs 1.3, spine 1 (relative to the reference body).
//! The output is the same file as `mocap retarget clip.bvh --model model.safetensors --out
//! out.bvh --arms 0.8 --legs 1.3`, byte for byte.

use std::path::Path;
use std::process::ExitCode;

use mocap_pipeline::{
    Method, RetargetConfig, Retargeter, SourceOptions, TrainedModel, source_baseline,
};
use mocap_skeleton::{Body, MappedClip, symmetric_ratios};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [clip, model, out, ratios @ ..] = args.as_slice() else {
        eprintln!(
            "usage: retarget_with_model CLIP.bvh MODEL.safetensors OUT.bvh [ARMS LEGS SPINE]"
        );
        return ExitCode::from(2);
    };
    match run(clip, model, out, ratios) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::FAILURE
        }
    }
}

fn run(
    clip: &str,
    model: &str,
    out: &str,
    ratios: &[String],
) -> Result<(), Box<dyn std::error::Error>> {
    let [arms, legs, spine] = match ratios {
        [] => [0.8, 1.3, 1.0],
        [a, l, s] => [a.parse()?, l.parse()?, s.parse()?],
        _ => return Err("give the three ratios ARMS LEGS SPINE, or none".into()),
    };
    let body = Body::reference().scaled(&symmetric_ratios(arms, legs, spine));
    // The clip on the canonical body (its joint map guessed), and the IK baseline on the
    // target body: what every method starts from.
    let source = MappedClip::read(clip, None)?;
    let baseline = source_baseline(&source, clip, &body, &SourceOptions::default())?;
    let model = TrainedModel::load(Path::new(model))?;
    let retargeter = Retargeter {
        config: RetargetConfig::with_method(Method::NetworkGuided),
        model: Some(&model),
        denoiser: None,
    };
    let result = retargeter.retarget(&baseline, &body, &|p| {
        eprint!("\roptimizing window {}/{}", p.done, p.total);
    })?;
    eprintln!();
    // Back at the source's own rate and frame count, in centimetres.
    let motion = &source.motion;
    let bvh = result
        .motion
        .resample_frames(motion.fps(), motion.frame_count())
        .to_bvh(1.0);
    mocap_io::write_atomically(Path::new(out), bvh.to_text().as_bytes())?;
    Ok(())
}
