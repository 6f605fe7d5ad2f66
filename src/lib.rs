//! rigtrack: real-time markerless motion capture for lab multi-camera rigs.
//!
//! The stages of a frame set, in order: [`capture`] (frame sources: V4L2, the simulated rig,
//! replay), [`pipeline`] (capture threads, the synchroniser, the real-time loop and the
//! per-frame-set step every driver shares), [`segment`] (the per-camera segmentation stage:
//! background model, fast mask, level set), [`track`] (the silhouette evidence, ICP, the
//! initialisation, the pose's status), [`prior`] (the motion database), [`output`] (sinks: the
//! pose link, JSON lines). Beneath them: [`geometry`] (twists, cameras, Plücker lines),
//! [`body`] (skeleton, shapes, pose, forward kinematics), [`motion`] (BVH, resampling, the
//! procedural gait), [`clock`]. The commands' engines: [`eval`], [`record`], [`preview`],
//! [`stream`], [`summary`]; [`resident`] maps the binary's memory at start-up. The rig file
//! lives in the `rig-config` crate, the wire protocol in `firmware-host`;
//! `docs/ARCHITECTURE.md` draws the whole.

#![warn(missing_docs)]

pub mod body;
pub mod calib;
pub mod capture;
pub mod clock;
pub mod error;
pub mod eval;
pub mod export;
pub mod geometry;
pub mod human;
pub mod latency;
pub mod motion;
pub mod output;
pub mod pipeline;
pub mod preview;
pub mod prior;
pub mod record;
pub mod resident;
pub mod segment;
pub mod stream;
pub mod summary;
pub mod track;

pub use error::Error;
