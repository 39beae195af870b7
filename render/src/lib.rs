//! Stick figures of canonical joint positions (SPEC.md's 21 joints, cm, y up, 60 fps), drawn
//! by this crate alone: an animated GIF of clips side by side, a self-contained page that plays
//! them in a browser, one joint's speed over time, and a contact sheet of poses. What is drawn
//! is what the pipeline computed (a browser-side BVH parser would misread rigs whose position
//! channels hold offsets).
//!
//! Each figure is a [`Track`]: its positions, its foot contacts, and a label naming the clip
//! and the method that made it, which the GIF's panels and the page's legend show.
//!
//! ```
//! use mocap_render::{Track, gif_bytes, html_page};
//! use mocap_skeleton::synthetic_walk;
//!
//! let walk = Track::new("synthetic walk", "the reference body", synthetic_walk(2.0));
//! // Every other frame of the 60 fps walk, at 30 fps.
//! let frames: Vec<usize> = (0..120).step_by(2).collect();
//! let gif = gif_bytes(&[walk.clone()], &frames, 30)?;
//! assert_eq!(&gif[..6], b"GIF89a");
//! let page = html_page(&[walk], &frames, 30)?;
//! assert!(page.contains("synthetic walk (the reference body)"));
//! # Ok::<(), mocap_render::RenderError>(())
//! ```
#![warn(missing_docs)]

mod animated;
mod canvas;
mod error;
mod layout;
mod page;
mod sheet;
mod trace;
mod track;

pub use animated::gif_bytes;
pub use error::RenderError;
pub use page::html_page;
pub use sheet::{SHEET_COLUMNS, contact_sheet_png};
pub use trace::trace_png;
pub use track::Track;
