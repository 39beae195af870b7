//! `inspect`: what a clip holds and how the pipeline reads it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use mocap_io::Bvh;
use mocap_pipeline::{ClipReport, LoadedClip, UnmappedReport, pose_of, positions_csv};
use mocap_skeleton::{JointMap, MappedClip, Motion};

use crate::clip::choose_map;
use crate::output::{print_result, write_output};

/// Arguments of `inspect`.
#[derive(Debug, clap::Args)]
pub(crate) struct InspectArgs {
    /// The BVH clip.
    clip: PathBuf,
    /// Joint map: a built-in name (cmu, cmu-3dsmax, cmu21, bandai), a TOML file, or `guess`.
    #[arg(long, default_value = "guess")]
    map: String,
    /// Also write every joint's world position at every frame, as the file is (its units,
    /// axes and frame rate), to this CSV file: `frame,joint,x,y,z`.
    #[arg(long, value_name = "CSV")]
    positions: Option<PathBuf>,
    /// Print the joint map as TOML (a starting point for a map file of one's own).
    #[arg(long)]
    print_map: bool,
    /// Print a JSON report instead of text.
    #[arg(long)]
    json: bool,
    /// Replace the --positions file if it exists.
    #[arg(long)]
    force: bool,
}

pub(crate) fn run(args: &InspectArgs) -> anyhow::Result<ExitCode> {
    let (map, origin) = choose_map(&args.map)?;
    let bvh = Bvh::read_file(&args.clip)?;
    // What needs no map comes first, so a rig that does not map still shows itself.
    let file_motion =
        Motion::from_bvh(&bvh, 1.0).with_context(|| format!("{}", args.clip.display()))?;
    if let Some(csv) = &args.positions {
        let text = positions_csv(&file_motion);
        write_output(csv, text.as_bytes(), args.force)?;
        eprintln!(
            "wrote {} ({} frames x {} joints)",
            csv.display(),
            bvh.frame_count(),
            bvh.joints().len()
        );
    }
    let first_pose = (file_motion.frame_count() > 0).then(|| file_motion.pose(0));
    let mapped = match MappedClip::new(&bvh, map) {
        Ok(mapped) => mapped,
        Err(error) => {
            let unmapped = UnmappedReport {
                path: &args.clip,
                bvh: &bvh,
                motion: &file_motion,
                draft: JointMap::draft(file_motion.skeleton(), pose_of(&first_pose)),
                error: error.to_string(),
            };
            let mut out = if args.json {
                serde_json::to_string_pretty(&unmapped.json())? + "\n"
            } else {
                unmapped.text()
            };
            if args.print_map {
                out.push('\n');
                out.push_str(&unmapped.draft.to_toml());
            }
            print_result(&out)?;
            eprintln!("error: {}: {error}", args.clip.display());
            return Ok(ExitCode::FAILURE);
        }
    };
    let clip = LoadedClip {
        path: args.clip.clone(),
        bvh,
        origin,
        mapped,
    };
    let report = ClipReport::new(&clip, file_motion.skeleton(), pose_of(&first_pose));
    let mut out = if args.json {
        serde_json::to_string_pretty(&report.json(&clip))? + "\n"
    } else {
        report.text(&clip)
    };
    if args.print_map {
        out.push('\n');
        out.push_str(&clip.mapped.map.to_toml());
    }
    print_result(&out)?;
    Ok(ExitCode::SUCCESS)
}
