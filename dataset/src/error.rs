//! The one error type of this crate.

/// Why a clip could not be prepared. A dataset run reports these per clip and goes on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// The clip has fewer frames than [`crate::DatasetConfig::shortest`].
    #[error("{frames} frames at 60 fps: too short, a clip needs {needed}")]
    TooShort {
        /// Frames the clip has at 60 fps.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
    /// The joint map does not fit the clip's rig.
    #[error(transparent)]
    Map(mocap_skeleton::SkeletonError),
    /// The T-poses give no Procrustes scale.
    #[error("no scale between the T-poses: {0}")]
    Procrustes(mocap_procrustes::ProcrustesError),
    /// A computation produced NaN or infinity.
    #[error("{0} are not finite")]
    NotFinite(&'static str),
    /// A bone ratio is not a positive number.
    #[error("bone ratio {0} is not a positive number")]
    BadRatio(f64),
    /// A target body's bone has no positive length.
    #[error(
        "the target body's bone to {joint} is {length} cm long; every bone needs a positive length"
    )]
    BadBone {
        /// The bone's child joint.
        joint: &'static str,
        /// Its length.
        length: f64,
    },
    /// Reading a clip or writing the dataset failed. The message names the file; the
    /// operating system's error is the `source`.
    #[error("{}", path.display())]
    Io {
        /// The file or folder.
        path: std::path::PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A clip could not be read.
    #[error(transparent)]
    Bvh(#[from] mocap_io::BvhError),
}
