//! Segmentation: a per-pixel background model learned from the empty scene, the fast
//! foreground mask, the exact distance transform of the silhouette boundary for ICP
//! correspondences, and mask quality metrics. All buffers are sized once per camera.

pub mod background;
pub mod distance;
pub mod levelset;
pub mod mask;
pub mod metrics;
pub mod run;

pub use background::BackgroundModel;
pub use distance::{BoundaryDistance, DistanceTransform};
pub use levelset::LevelSet;
pub use mask::MaskCleaner;
pub use metrics::MaskScore;
