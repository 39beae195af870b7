//! `retarget --onto rig.bvh`: reads the rig ([`mocap_ik::OntoRig`] poses it) and reports the
//! fit.

use std::path::Path;

use anyhow::Context;
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use mocap_ik::{OntoFit, OntoRig, RestPose, UpAxis};
use mocap_io::Bvh;
use mocap_skeleton::MappedClip;

use crate::clip::choose_map;

/// `--rest`'s parser, each name with what it means.
pub(crate) fn rest_parser() -> impl TypedValueParser<Value = RestPose> {
    PossibleValuesParser::new([
        PossibleValue::new("first-frame")
            .help("The rig's first frame (zero rotations when it has no frame)"),
        PossibleValue::new("zero").help(
            "Every rotation zero: the pose of the offsets (a bind pose saved as the hierarchy)",
        ),
    ])
    .map(|name| name.parse::<RestPose>().expect("one of the names offered"))
}

/// `--onto-up`'s parser, each name with what it means.
pub(crate) fn up_parser() -> impl TypedValueParser<Value = UpAxis> {
    PossibleValuesParser::new([
        PossibleValue::new("auto")
            .help("From the rest pose: the axis nearest the direction from the feet to the head"),
        PossibleValue::new("y").help("Y up (BVH's usual convention, and this project's)"),
        PossibleValue::new("z").help("Z up (as Blender can export)"),
    ])
    .map(|name| name.parse::<UpAxis>().expect("one of the names offered"))
}

/// Reads the rig at `path` through `map` (a built-in name, a TOML file, or `guess`).
pub(crate) fn load_rig(
    path: &Path,
    map: &str,
    rest: RestPose,
    up: UpAxis,
) -> anyhow::Result<OntoRig> {
    let (map, _) = choose_map(map)?;
    let what = || format!("rig {}", path.display());
    let bvh = Bvh::read_file(path).with_context(what)?;
    let mapped = MappedClip::new(&bvh, map).with_context(what)?;
    OntoRig::new(mapped, rest, up)
        .map_err(anyhow::Error::new)
        .with_context(|| format!("{} (pass --onto-up)", what()))
}

/// The fit and the rig it was on, for `--json`.
pub(crate) fn fit_json(fit: &OntoFit, rig: &OntoRig, path: &Path) -> serde_json::Value {
    serde_json::json!({
        "rig": path.display().to_string(),
        "map": rig.mapped.map.name,
        "joints": rig.mapped.motion.skeleton().len(),
        "cm_per_unit": rig.mapped.unit,
        "up": rig.up,
        "rest": rig.rest.name(),
        "fit_mean_cm": fit.mean,
        "fit_worst_cm": fit.worst,
        "feet_worst_cm": fit.feet_worst,
        "hips_worst_cm": fit.hips_worst,
        "frames_feet_not_reached": fit.frames_not_reached,
    })
}

/// The fit and the rig it was on, as a line of the text summary.
pub(crate) fn fit_line(fit: &OntoFit, rig: &OntoRig, path: &Path) -> String {
    format!(
        "  on the rig {} ({} joints, map {}, {} cm per unit, {} up, rest pose {}): ankles and \
         toes within {:.3} cm of the answer, hips {:.2} cm at most (sunk where the rig's pelvis \
         leaves a leg short), every point {:.2} cm on average ({:.2} cm at most: the rig's own \
         pelvis and shoulders)\n",
        path.display(),
        rig.mapped.motion.skeleton().len(),
        rig.mapped.map.name,
        rig.mapped.unit,
        rig.up,
        rig.rest.name(),
        fit.feet_worst,
        fit.hips_worst,
        fit.mean,
        fit.worst,
    )
}
