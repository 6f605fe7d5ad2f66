//! The pose vector: one value per DoF of a skeleton, in the order of
//! [`Skeleton::dof_names`](super::Skeleton::dof_names). Translations in metres, angles in
//! radians. Fixed capacity so poses are `Copy` and never allocate.

use super::skeleton::{JointKind, Skeleton};
use glam::DVec3;

/// Capacity of a pose vector (the default humanoid uses 34).
pub const MAX_DOF: usize = 48;

/// A body pose: root translation and rotation vector, then each joint's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    values: [f64; MAX_DOF],
    len: usize,
}

impl Default for Pose {
    /// A pose with no values: a placeholder for buffers sized before a skeleton is known.
    fn default() -> Self {
        Pose {
            values: [0.0; MAX_DOF],
            len: 0,
        }
    }
}

impl Pose {
    /// The rest pose (all values zero) of `skeleton`.
    pub fn zero(skeleton: &Skeleton) -> Self {
        Pose {
            values: [0.0; MAX_DOF],
            len: skeleton.dof_count(),
        }
    }

    /// A pose from explicit values; `None` when the count exceeds [`MAX_DOF`].
    pub fn from_values(values: &[f64]) -> Option<Self> {
        if values.len() > MAX_DOF {
            return None;
        }
        let mut pose = Pose {
            values: [0.0; MAX_DOF],
            len: values.len(),
        };
        pose.values[..values.len()].copy_from_slice(values);
        Some(pose)
    }

    /// The values, one per DoF.
    pub fn values(&self) -> &[f64] {
        &self.values[..self.len]
    }

    /// Mutable values, one per DoF.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values[..self.len]
    }

    /// Root translation, metres (the first three values).
    pub fn root_translation(&self) -> DVec3 {
        DVec3::new(self.values[0], self.values[1], self.values[2])
    }

    /// Sets the root translation, metres.
    pub fn set_root_translation(&mut self, t: DVec3) {
        self.values[..3].copy_from_slice(&t.to_array());
    }

    /// Root rotation vector, radians (values 3..6).
    pub fn root_rotation(&self) -> DVec3 {
        DVec3::new(self.values[3], self.values[4], self.values[5])
    }

    /// Sets the root rotation vector, radians.
    pub fn set_root_rotation(&mut self, r: DVec3) {
        self.values[3..6].copy_from_slice(&r.to_array());
    }

    /// The values of joint `joint` of `skeleton` (3 for ball joints, 1 for hinges).
    pub fn joint_values<'a>(&'a self, skeleton: &Skeleton, joint: usize) -> &'a [f64] {
        let j = &skeleton.joints()[joint];
        &self.values[j.dof_start..j.dof_start + j.kind.dof_count()]
    }

    /// Sets a ball joint's rotation vector (radians); ignored for other joint types.
    pub fn set_ball(&mut self, skeleton: &Skeleton, joint: usize, r: DVec3) {
        let j = &skeleton.joints()[joint];
        if j.kind == JointKind::Ball {
            self.values[j.dof_start..j.dof_start + 3].copy_from_slice(&r.to_array());
        }
    }

    /// Sets a hinge angle (radians); ignored for other joint types.
    pub fn set_hinge(&mut self, skeleton: &Skeleton, joint: usize, angle: f64) {
        let j = &skeleton.joints()[joint];
        if matches!(j.kind, JointKind::Hinge { .. }) {
            self.values[j.dof_start] = angle;
        }
    }

    /// True when every value is finite.
    pub fn is_finite(&self) -> bool {
        self.values().iter().all(|v| v.is_finite())
    }

    /// Clamps every joint value to its limits (the root is unlimited).
    pub fn clamp_to_limits(&mut self, skeleton: &Skeleton) {
        for j in skeleton.joints() {
            for k in 0..j.kind.dof_count().min(3) {
                if j.kind == JointKind::Root {
                    continue;
                }
                let (lo, hi) = j.limits[k];
                let v = &mut self.values[j.dof_start + k];
                *v = v.clamp(lo, hi);
            }
        }
    }
}
