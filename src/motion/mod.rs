//! Motion: pose sequences over time. BVH import and export, resampling to a camera rate,
//! looping cyclic clips, placing a motion in the capture volume, and the procedural gait.

pub mod bvh;
pub mod clip;
pub mod gait;
pub mod select;

pub use bvh::{load_bvh_motion, BvhError, BvhFile};
pub use clip::{Motion, Placement};
pub use gait::{generate as generate_gait, GaitError, GaitParams, GaitStyle};
