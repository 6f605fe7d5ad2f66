//! The articulated body: a joint tree with joint types and limits, the body shapes attached to
//! it, the pose vector, and forward kinematics (transform chain and product of exponentials).

pub mod dimensions;
pub mod humanoid;
pub mod kinematics;
pub mod pose;
pub mod raster;
pub mod shapes;
pub mod skeleton;

pub use dimensions::{Dimension, DIMENSIONS, DIMENSION_COUNT};
pub use humanoid::{humanoid, nominal_humanoid, BodyModel, HumanoidError};
pub use pose::{Pose, MAX_DOF};
pub use shapes::{BodyPart, PlacedShape, Shape, ShapeKind};
pub use skeleton::{Joint, JointKind, Skeleton, MAX_JOINTS};
