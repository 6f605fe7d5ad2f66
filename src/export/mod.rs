//! Files a biomechanics lab opens: the tracked joint centres and a few virtual surface markers
//! per segment ([`markers`]) as C3D ([`c3d`], with the `c3dio` crate) and as OpenSim's TRC text
//! ([`trc`]), in millimetres, with the frame rate and point labels. BVH export is
//! [`crate::motion::bvh::write_bvh`].

pub mod c3d;
pub mod markers;
pub mod trc;

pub use markers::{MarkerFrames, MarkerSet};
