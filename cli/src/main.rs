//! `mocap`: the motion-retargeting pipeline from the command line.
//!
//! `mocap <command>` once installed (`cargo install --path cli`), or
//! `cargo run --release -p cli -- <command>`; `--help` on any command says what it takes.
//! Results go to stdout (`--json` where a program reads them), messages and progress to
//! stderr. Exit codes: 0 success, 1 failure, 2 usage error.

mod clip;
mod demo;
mod denoise;
mod eval;
mod inspect;
mod model;
mod onto;
mod output;
mod prepare;
mod render;
mod retarget;
mod train;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Deep-learning motion retargeting (Jang et al. 2018): fit captured motion to other bodies.
#[derive(Debug, Parser)]
#[command(
    name = "mocap",
    version,
    about = "Deep-learning motion retargeting (Jang et al. 2018): fit captured motion to other bodies",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The whole pipeline in under a minute on a synthetic walk: dataset, a small network,
    /// three bodies, pictures and the eval table. Run this first.
    Demo(demo::DemoArgs),
    /// Show a clip: skeleton, frame rate, duration, joint map, foot contacts.
    Inspect(inspect::InspectArgs),
    /// Make a training dataset: normalize clips, retarget them to 27 bodies, cut windows.
    Prepare(prepare::PrepareArgs),
    /// Fit a clip to a body of other proportions (BVH in, BVH out) by a named method: the IK
    /// baseline, its refinements, the paper's prediction, the network-guided pipeline.
    Retarget(retarget::RetargetArgs),
    /// Measure retargeting quality (bone lengths, foot skating, floor, trajectory, jerk,
    /// lift-off) for every method the inputs allow: per clip and overall.
    Eval(eval::EvalArgs),
    /// Draw clips side by side: an animated GIF, or an HTML page that plays them.
    Render(render::RenderArgs),
    /// Train the paper's network on a dataset from `prepare`; a checkpoint after every epoch.
    Train(train::TrainArgs),
    /// Train a denoiser of capture on a dataset's normalized sources (for `--denoiser`): a
    /// learned answer to noisy capture, where `eval`'s `filtered` row is a low-pass.
    TrainDenoiser(denoise::TrainDenoiserArgs),
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Inspect(args) => inspect::run(&args),
        Command::Prepare(args) => prepare::run(&args),
        Command::Retarget(args) => retarget::run(&args),
        Command::Train(args) => train::run(&args),
        Command::TrainDenoiser(args) => denoise::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Render(args) => render::run(&args),
    }
}

fn main() -> ExitCode {
    // Stopped by a signal, a command leaves no partial output behind (`prepare`'s dataset
    // folder can be gigabytes); every other output is written whole or not at all.
    let cleanup = ctrlc::set_handler(|| {
        mocap_dataset::remove_partial_outputs();
        std::process::exit(130);
    });
    if let Err(error) = cleanup {
        eprintln!("warning: partial outputs will stay behind if the run is interrupted: {error}");
    }
    match run() {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn command_line_is_consistent() {
        Cli::command().debug_assert();
    }
}
