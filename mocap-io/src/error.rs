//! The one error type of this crate.

use std::fmt;
use std::path::{Path, PathBuf};

/// Everything that can go wrong reading, building or writing a BVH.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BvhError {
    /// The text is not a valid BVH; `line` and `column` (1-based, in characters) say where.
    #[error("{}: {problem}", Location(path.as_deref(), *line, *column))]
    Syntax {
        /// The file, when read from one.
        path: Option<PathBuf>,
        /// 1-based line number.
        line: usize,
        /// 1-based column, in characters.
        column: usize,
        /// What was wrong there.
        problem: Problem,
    },
    /// Parts given to [`crate::Bvh::new`] (or values set in place) break an invariant.
    #[error("invalid BVH: {what}")]
    Invalid {
        /// What is wrong.
        what: String,
    },
    /// The file could not be read or written. The message names the file; the operating
    /// system's error is the `source` (printed after it by error reporters, not repeated).
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
}

impl BvhError {
    pub(crate) fn invalid(what: String) -> BvhError {
        BvhError::Invalid { what }
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> BvhError {
        BvhError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// Attaches the file name to a syntax error, so the message says where to look.
    pub(crate) fn in_file(self, file: &Path) -> BvhError {
        match self {
            BvhError::Syntax {
                line,
                column,
                problem,
                ..
            } => BvhError::Syntax {
                path: Some(file.to_path_buf()),
                line,
                column,
                problem,
            },
            other => other,
        }
    }

    /// The 1-based line of a syntax error.
    pub fn line(&self) -> Option<usize> {
        match self {
            BvhError::Syntax { line, .. } => Some(*line),
            _ => None,
        }
    }
}

/// `file.bvh:12:5` (the form editors jump to) or, for text without a file, `line 12, column 5`.
struct Location<'a>(Option<&'a Path>, usize, usize);

impl fmt::Display for Location<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(path) => write!(f, "{}:{}:{}", path.display(), self.1, self.2),
            None => write!(f, "line {}, column {}", self.1, self.2),
        }
    }
}

/// What a syntax error found wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Problem {
    /// Another token was expected here.
    #[error("expected {expected}, found `{found}`")]
    Expected {
        /// What the grammar wants here.
        expected: &'static str,
        /// What the file has.
        found: String,
    },
    /// The file ends where more was expected.
    #[error("the file ends where {expected} was expected")]
    UnexpectedEnd {
        /// What the grammar wants here.
        expected: &'static str,
    },
    /// A word that is no BVH keyword stands where a keyword was expected.
    #[error("unknown keyword `{0}` (expected JOINT, End Site, OFFSET, CHANNELS or `}}`)")]
    UnknownKeyword(String),
    /// A value is not a number.
    #[error("`{0}` is not a number")]
    NotANumber(String),
    /// A value is NaN or infinite.
    #[error("`{0}` is not a finite number")]
    NotFinite(String),
    /// A count (channels, frames) is not a non-negative whole number.
    #[error("`{0}` is not a whole number")]
    NotACount(String),
    /// A channel name is unknown.
    #[error("unknown channel `{0}` (expected Xposition, ..., Zrotation)")]
    UnknownChannel(String),
    /// A joint has no name.
    #[error("joint without a name")]
    EmptyName,
    /// Two joints share a name.
    #[error("joint name `{0}` appears twice")]
    DuplicateName(String),
    /// A joint has two `OFFSET`s, two `CHANNELS` lines or two `End Site`s.
    #[error("joint `{joint}` has a second {what}")]
    Repeated {
        /// The joint.
        joint: String,
        /// `OFFSET`, `CHANNELS` or `End Site`.
        what: &'static str,
    },
    /// A joint has no `OFFSET`.
    #[error("joint `{0}` has no OFFSET")]
    MissingOffset(String),
    /// A frame line has too few or too many values.
    #[error("frame {frame} has {found} values, the hierarchy declares {expected} channels")]
    ValueCount {
        /// 0-based frame index.
        frame: usize,
        /// Channels declared by the hierarchy.
        expected: usize,
        /// Values on the line.
        found: usize,
    },
    /// The number of frame lines disagrees with `Frames:`.
    #[error("`Frames: {declared}` but the file has {found} frame lines")]
    FrameCount {
        /// The count in the header.
        declared: usize,
        /// The lines present.
        found: usize,
    },
    /// `Frame Time:` is not positive.
    #[error("frame time `{0}` must be a positive number of seconds")]
    BadFrameTime(String),
    /// The bytes are not UTF-8 text.
    #[error("the file is not UTF-8 text")]
    NotText,
}
