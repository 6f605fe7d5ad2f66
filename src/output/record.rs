//! Turning a tracker pose into a pose-link record, and the Hello that describes the layout.

use crate::body::{JointKind, Pose, Skeleton};
use crate::geometry::rotation::rotvec_to_quat;
use firmware_host::{
    dof_names_hash, Hello, PoseRecord, PoseStatus, HUMANOID_SKELETON_ID, MAX_DOF, PROTOCOL_VERSION,
};
use glam::{DQuat, DVec3};

/// What the tracker knows about a pose besides its values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseInfo {
    /// Sequence number of the record.
    pub seq: u32,
    /// Capture time of the frame set, microseconds.
    pub capture_us: u64,
    /// Time of hand-over to the output, microseconds.
    pub emit_us: u64,
    /// How the pose was obtained.
    pub status: PoseStatus,
    /// Views that contributed.
    pub views_used: u8,
    /// ICP iterations spent.
    pub icp_iterations: u8,
    /// Fit residual, pixels.
    pub residual: f32,
}

/// The Hello for poses of `skeleton` at `rate` poses per second.
pub fn hello_for(skeleton: &Skeleton, rate: f64) -> Hello {
    Hello {
        protocol_version: PROTOCOL_VERSION,
        skeleton_id: HUMANOID_SKELETON_ID,
        dof_names_hash: dof_names_hash(skeleton.dof_names().iter().map(String::as_str)),
        dof_count: skeleton.dof_count().min(MAX_DOF) as u8,
        nominal_rate_mhz: (rate * 1000.0).round().clamp(0.0, u32::MAX as f64) as u32,
    }
}

/// The record for `pose`. A pose with any non-finite value is never sent as such: its values
/// are zeroed and it is marked LOST.
pub fn pose_record(pose: &Pose, info: &PoseInfo) -> PoseRecord {
    let finite = pose.is_finite() && info.residual.is_finite();
    let mut dofs = heapless::Vec::new();
    for &v in pose.values().iter().take(MAX_DOF) {
        // Capacity is MAX_DOF and at most MAX_DOF values are pushed.
        let _ = dofs.push(if finite { v as f32 } else { 0.0 });
    }
    let (position, orientation) = if finite {
        let t = pose.root_translation();
        let q = rotvec_to_quat(pose.root_rotation());
        (
            [t.x as f32, t.y as f32, t.z as f32],
            [q.w as f32, q.x as f32, q.y as f32, q.z as f32],
        )
    } else {
        ([0.0; 3], [1.0, 0.0, 0.0, 0.0])
    };
    PoseRecord {
        seq: info.seq,
        capture_us: info.capture_us,
        emit_us: info.emit_us,
        status: if finite {
            info.status
        } else {
            PoseStatus::Lost
        },
        views_used: info.views_used,
        icp_iterations: info.icp_iterations,
        residual: if finite { info.residual } else { 0.0 },
        root_position: position,
        root_orientation: orientation,
        dofs,
    }
}

/// A joint's rotation in its parent-aligned frame from a received `record`: the root's
/// orientation (world frame), a ball joint's rotation vector, a hinge's angle about its axis,
/// identity for a fixed joint; `kind` and `dof_start` are the joint's in the skeleton the
/// record's values follow. A value the record lacks counts as 0.
pub fn joint_rotation(record: &PoseRecord, kind: JointKind, dof_start: usize) -> DQuat {
    let value = |i: usize| f64::from(record.dofs.get(i).copied().unwrap_or(0.0));
    let s = dof_start;
    match kind {
        JointKind::Root => {
            let [w, x, y, z] = record.root_orientation.map(f64::from);
            DQuat::from_xyzw(x, y, z, w).normalize()
        }
        JointKind::Ball => rotvec_to_quat(DVec3::new(value(s), value(s + 1), value(s + 2))),
        JointKind::Hinge { axis } => DQuat::from_axis_angle(axis, value(s)),
        JointKind::Fixed => DQuat::IDENTITY,
    }
}
