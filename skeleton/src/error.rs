//! The one error type of this crate.

/// What can go wrong building skeletons, mapping joints or reading joint maps.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SkeletonError {
    /// The BVH could not be read.
    #[error(transparent)]
    Bvh(#[from] mocap_io::BvhError),
    /// A joint's channels cannot be read as one rotation (an axis listed twice).
    #[error("joint `{joint}`: {what}")]
    Layout {
        /// The joint's name.
        joint: String,
        /// What is wrong with its channels.
        what: String,
    },
    /// A joint map names joints the skeleton does not have.
    #[error("{}", unmapped_message(map, missing, available))]
    Unmapped {
        /// The map's name.
        map: String,
        /// For each canonical joint that found no source point: its name, what the map
        /// tried, and the closest names in the skeleton.
        missing: Vec<MissingJoint>,
        /// Every joint name of the skeleton.
        available: Vec<String>,
    },
    /// The mapped rig is no body to retarget (every bone of length zero, legs of no length).
    #[error("joint map `{map}` places no body on this rig: {what}")]
    NoBody {
        /// The map's name.
        map: String,
        /// What was found.
        what: String,
    },
    /// A joint map file is not valid.
    #[error("joint map {source_name}: {what}")]
    MapFile {
        /// The file (or "built-in NAME").
        source_name: String,
        /// What is wrong.
        what: String,
    },
}

/// One canonical joint a map could not place (see [`SkeletonError::Unmapped`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MissingJoint {
    /// The canonical joint's name (`LeftToe`, ...).
    pub canonical: &'static str,
    /// The source points the map tried, as written in the map.
    pub tried: Vec<String>,
    /// The names in the skeleton closest to what was tried.
    pub closest: Vec<String>,
}

fn unmapped_message(map: &str, missing: &[MissingJoint], available: &[String]) -> String {
    let mut out = format!(
        "joint map `{map}` does not fit this skeleton: {} of 21 canonical joints found no source",
        missing.len()
    );
    for joint in missing {
        out.push_str(&format!(
            "\n  {}: tried {}; closest in the file: {}",
            joint.canonical,
            joint.tried.join(", "),
            if joint.closest.is_empty() {
                "none".to_string()
            } else {
                joint.closest.join(", ")
            }
        ));
    }
    out.push_str(&format!(
        "\n  the file's joints: {}\n  (pass another --map, or a TOML map file; `--map guess` shows a guess)",
        available.join(", ")
    ));
    out
}
