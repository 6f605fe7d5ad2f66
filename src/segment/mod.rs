//! Segmentation: a per-pixel background model learned from the empty scene, the fast
//! foreground mask, the exact distance transform of the silhouette boundary, the bucketed
//! nearest-boundary search ICP's correspondences use, and mask quality metrics. All buffers are sized once per camera.

pub mod background;
pub mod distance;
pub mod edges;
pub mod foreground;
pub mod levelset;
pub mod mask;
pub mod metrics;
pub mod nearest;
pub mod overlay;
pub mod run;
pub mod skin;
pub mod stage;

pub use background::BackgroundModel;
pub use distance::{BoundaryDistance, DistanceTransform};
pub use foreground::LocalForeground;
pub use levelset::LevelSet;
pub use mask::MaskCleaner;
pub use metrics::MaskScore;
pub use nearest::NearestBoundary;
pub use stage::{FrameIn, SegmentRequest, SegmentedView, Segmenter, ViewState};
