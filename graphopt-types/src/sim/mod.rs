//! Simulated worlds with ground truth, so the project needs no dataset of its own.
//!
//! Every simulator is deterministic for a given seed.

pub mod ba;
pub mod sim3;
pub mod world2d;
pub mod world3d;
