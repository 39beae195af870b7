//! The kinematic optimizer of Jang et al. 2018, Section 3.2 (not built yet).
//!
//! This crate will optimize the decoder's input (the latent variable) with the network's weights
//! frozen, by argmin's L-BFGS, so that the output keeps the target body's bone lengths, plants
//! the feet in contact and follows the predicted trajectory.
