//! BVH motion capture in and out, exact and robust.
//!
//! [`Bvh`] holds a file as it is: the joint hierarchy (names, parents, offsets, channel
//! layouts, End Sites) and one row of channel values per frame, in the file's own units
//! (positions) and degrees (rotations). Nothing is converted on the way in or out, so
//! `Bvh::parse(&bvh.to_text())` gives back the same values bit for bit.
//!
//! The reader takes what real files contain: any number and order of channels on any joint,
//! End Sites, names with spaces or colons (`mixamorig:Hips`), LF, CRLF or CR line ends, tabs, a
//! UTF-8 byte-order mark, `Frame Time:` with or without spaces and keywords in any case. Any
//! other input gives a [`BvhError`] with the line and column and what was expected there; no
//! input makes it panic.
//!
//! Geometry (forward kinematics, rotations) lives in `mocap-skeleton`; this crate is the file
//! format only.
//!
//! ```
//! use mocap_io::{Bvh, Channel};
//!
//! let text = "HIERARCHY
//! ROOT Hips
//! {
//!     OFFSET 0 0 0
//!     CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
//!     JOINT mixamorig:Left Leg
//!     {
//!         OFFSET 10 -40 0
//!         CHANNELS 3 Zrotation Xrotation Yrotation
//!         End Site
//!         {
//!             OFFSET 0 -40 0
//!         }
//!     }
//! }
//! MOTION
//! Frames: 2
//! Frame Time: 0.0333333
//! 0 90 0 0 0 0 0 0 0
//! 1 90 0 0 0 0 45 0 0
//! ";
//! let bvh = Bvh::parse(text)?;
//! assert_eq!(bvh.joints()[1].name, "mixamorig:Left Leg");
//! assert_eq!(bvh.joints()[1].channels[0], Channel::Zrotation);
//! assert_eq!(bvh.frame_count(), 2);
//! assert_eq!(bvh.joint_values(1, 1), &[45.0, 0.0, 0.0]);
//!
//! // Written text reads back to the very same values.
//! assert_eq!(Bvh::parse(&bvh.to_text())?, bvh);
//!
//! // Errors say where.
//! let error = Bvh::parse(&text.replace("45", "4x5")).unwrap_err();
//! assert_eq!(error.to_string(), "line 20, column 14: `4x5` is not a number");
//! # Ok::<(), mocap_io::BvhError>(())
//! ```
#![warn(missing_docs)]

mod bvh;
mod error;
mod parse;
mod write;

#[cfg(feature = "bvh_anim")]
mod anim;

use std::path::Path;

pub use bvh::{Bvh, Channel, Joint};
pub use error::{BvhError, Problem};
pub use write::write_atomically;

impl Bvh {
    /// Reads BVH text (a leading byte-order mark is skipped).
    pub fn parse(text: &str) -> Result<Bvh, BvhError> {
        parse::parse(text)
    }

    /// Reads BVH bytes, which must be UTF-8 text (a byte-order mark is skipped).
    pub fn from_bytes(bytes: &[u8]) -> Result<Bvh, BvhError> {
        let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
        match std::str::from_utf8(bytes) {
            Ok(text) => parse::parse(text),
            Err(error) => {
                let valid = &bytes[..error.valid_up_to()];
                let line = 1 + valid.iter().filter(|&&b| b == b'\n').count();
                let line_start = valid.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
                let column = 1 + String::from_utf8_lossy(&valid[line_start..])
                    .chars()
                    .count();
                Err(BvhError::Syntax {
                    path: None,
                    line,
                    column,
                    problem: Problem::NotText,
                })
            }
        }
    }

    /// Reads a BVH file; errors name the file.
    pub fn read_file(path: impl AsRef<Path>) -> Result<Bvh, BvhError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|error| BvhError::io(path, error))?;
        Bvh::from_bytes(&bytes).map_err(|error| error.in_file(path))
    }

    /// The file as text: tab-indented hierarchy, LF line ends, every value in the shortest
    /// form that reads back to the same `f64`.
    pub fn to_text(&self) -> String {
        write::to_text(self)
    }

    /// Writes the file atomically (temporary name, then rename): an interrupted write never
    /// leaves a half-written file at `path`.
    pub fn write_file(&self, path: impl AsRef<Path>) -> Result<(), BvhError> {
        write_atomically(path.as_ref(), self.to_text().as_bytes())
    }
}
