//! Pose estimation: model contours, image evidence, silhouette point-to-line ICP on the twist
//! chain with a fixed-size solver, automatic initialisation, and the per-frame-set tracker.

pub mod calibrate;
pub mod collision;
pub mod contour;
pub mod evidence;
pub mod icp;
pub mod init;
pub mod recovery;
pub mod residual;
pub mod solver;
pub mod tracker;
pub mod twist;

pub use icp::{Correspondence, Icp, IcpReport, IcpSettings, PriorTerm, SkinMatches};
pub use tracker::{TrackOutput, Tracker};
