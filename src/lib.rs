//! rigtrack: real-time markerless motion capture for lab multi-camera rigs.
//!
//! This crate holds the tracker's building blocks: [`geometry`] (twists, cameras, Plücker
//! lines), [`body`] (skeleton, shapes, pose, forward kinematics) and [`summary`] (the
//! human-readable description of a rig). The rig file itself lives in the `rig-config` crate.

pub mod body;
pub mod capture;
pub mod clock;
pub mod error;
pub mod geometry;
pub mod motion;
pub mod output;
pub mod preview;
pub mod record;
pub mod stream;
pub mod summary;

pub use error::Error;
