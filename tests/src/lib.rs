//! End-to-end tests over the whole retargeting pipeline live in `tests/tests/`; this library
//! holds what they share.
#![warn(missing_docs)]

pub mod mocap_data;
