//! The one error type of this crate.

/// Why a picture could not be encoded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// The PNG encoder failed.
    #[error("encoding the PNG: {0}")]
    Png(String),
    /// The GIF encoder failed.
    #[error("encoding the GIF: {0}")]
    Gif(String),
    /// Nothing to draw: no track, or a track of no frames.
    #[error("nothing to draw: {0}")]
    Empty(&'static str),
}
