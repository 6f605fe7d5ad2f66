//! rigtrack: real-time markerless motion capture for lab multi-camera rigs.
//!
//! This crate holds the tracker's building blocks: [`geometry`] (twists, cameras, Plücker
//! lines), [`body`] (skeleton, shapes, pose, forward kinematics), [`motion`] (BVH, resampling,
//! the procedural gait), [`capture`] (frame sources: the simulated rig, replay), [`output`]
//! (the pose link and JSON lines), and the commands' engines ([`record`], [`preview`],
//! [`stream`], [`summary`]). The rig file lives in the `rig-config` crate, the wire protocol in
//! `firmware-host`.

#![warn(missing_docs)]

pub mod body;
pub mod capture;
pub mod clock;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod latency;
pub mod motion;
pub mod output;
pub mod pipeline;
pub mod preview;
pub mod prior;
pub mod record;
pub mod segment;
pub mod stream;
pub mod summary;
pub mod track;

pub use error::Error;
