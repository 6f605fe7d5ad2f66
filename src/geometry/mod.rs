//! Geometry on glam (f64): se(3) twists, rotation helpers, the pinhole camera with lens
//! distortion, and Plücker lines of camera rays.

pub mod camera;
pub mod plucker;
pub mod rotation;
pub mod twist;

pub use camera::{PinholeCamera, Ray};
pub use plucker::PluckerLine;
pub use twist::{skew, Twist};
