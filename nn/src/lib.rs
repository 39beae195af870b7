//! The retargeting network, from scratch on ndarray (not built yet).
//!
//! This crate will hold a reverse-mode autodiff tape of a closed set of ops, the layers of the
//! paper's Table 1 (conv1d, max-pool, upsampling, dense, ReLU, ELU), its losses, Adam, training
//! and `.safetensors` checkpoints.
