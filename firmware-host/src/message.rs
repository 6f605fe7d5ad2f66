//! The messages of the pose link.

use heapless::Vec;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// Version of the wire format; a receiver refuses a Hello with another major version.
pub const PROTOCOL_VERSION: u16 = 1;
/// Most DoF values a Pose may carry.
pub const MAX_DOF: usize = 48;
/// Most cameras a Status may report.
pub const MAX_CAMERAS: usize = 16;

/// Sent when the link (re)connects, then again just before every Status (once a second), so a
/// listener that joins late learns the layout: what the following Pose messages mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct Hello {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub protocol_version: u16,
    /// Which skeleton the DoF values belong to ([`crate::HUMANOID_SKELETON_ID`] for the default).
    pub skeleton_id: u16,
    /// [`crate::dof_names_hash`] of the DoF names in order: a receiver compiled for another
    /// layout can tell.
    pub dof_names_hash: u32,
    /// DoF values per Pose.
    pub dof_count: u8,
    /// Nominal pose rate, millihertz (60 fps = 60000).
    pub nominal_rate_mhz: u32,
}

/// How a pose was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum PoseStatus {
    /// Fitted to the images.
    Tracked,
    /// From the motion prior alone (too few usable views): a prediction, not a measurement.
    Predicted,
    /// Fitted, but with fewer views or iterations than configured, a high residual, or a
    /// hypothesis not yet settled (a facing two views cannot tell, a search under way).
    Degraded,
    /// No pose: the track is lost; the values repeat the last good pose and must not be used.
    Lost,
}

/// One tracked pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct PoseRecord {
    /// Sequence number, +1 per pose sent; a gap means poses were lost on the way.
    pub seq: u32,
    /// Capture time of the frame set, monotonic microseconds.
    pub capture_us: u64,
    /// Time the pose was handed to the link, monotonic microseconds.
    pub emit_us: u64,
    /// How the pose was obtained.
    pub status: PoseStatus,
    /// Camera views that contributed.
    pub views_used: u8,
    /// ICP iterations spent.
    pub icp_iterations: u8,
    /// Final fit residual, pixels (root mean square).
    pub residual: f32,
    /// Root position in the world frame, metres (y up).
    pub root_position: [f32; 3],
    /// Root orientation as a unit quaternion (w, x, y, z).
    pub root_orientation: [f32; 4],
    /// One value per DoF in the skeleton's order (radians for angles, metres for translations).
    pub dofs: Vec<f32, MAX_DOF>,
}

impl PoseRecord {
    /// True when every number is finite. The protocol forbids NaN and infinities: an encoder
    /// refuses such a pose and a decoder reports it as damaged.
    pub fn is_finite(&self) -> bool {
        self.residual.is_finite()
            && self.root_position.iter().all(|v| v.is_finite())
            && self.root_orientation.iter().all(|v| v.is_finite())
            && self.dofs.iter().all(|v| v.is_finite())
    }
}

/// Link and rig health, sent once per second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct Status {
    /// Time since the tracker started, milliseconds.
    pub uptime_ms: u64,
    /// Poses dropped before the link because the output queue was full (oldest first).
    pub queue_drops: u32,
    /// Poses dropped while the port was unavailable.
    pub link_drops: u32,
    /// Dropped frames per camera since start, in rig order.
    pub camera_drops: Vec<u32, MAX_CAMERAS>,
}

/// Everything that travels on the link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub enum Message {
    /// What the following poses mean (postcard variant 0).
    Hello(Hello),
    /// A pose (variant 1).
    Pose(PoseRecord),
    /// Health (variant 2).
    Status(Status),
}
