//! Forward kinematics: the transform chain W_j = W_parent · T(offset_j) · R_j, and the seed's
//! product of exponentials M_j(θ) = exp(ξ̂_root) ∏_{i ∈ chain(j)} exp(θ_i ξ̂_i) M_j(0), plus the
//! rest-pose twist of every DoF for the tracker's linearisation.

use super::pose::Pose;
use super::skeleton::{JointKind, Skeleton, MAX_JOINTS};
use crate::geometry::rotation::rotvec_to_mat3;
use crate::geometry::Twist;
use glam::{DAffine3, DMat3, DVec3};

/// The rotation a joint applies in its own frame for its pose values.
fn joint_rotation(kind: JointKind, values: &[f64]) -> DMat3 {
    match kind {
        JointKind::Root => rotvec_to_mat3(DVec3::new(values[3], values[4], values[5])),
        JointKind::Ball => rotvec_to_mat3(DVec3::new(values[0], values[1], values[2])),
        JointKind::Hinge { axis } => DMat3::from_axis_angle(axis, values[0]),
        JointKind::Fixed => DMat3::IDENTITY,
    }
}

/// Joint-to-world transform of every joint by the transform chain; writes `out[..joints]`.
/// `out` must hold at least as many entries as the skeleton has joints.
pub fn forward_kinematics(skeleton: &Skeleton, pose: &Pose, out: &mut [DAffine3]) {
    let values = pose.values();
    for (i, joint) in skeleton.joints().iter().enumerate() {
        let v = &values[joint.dof_start..joint.dof_start + joint.kind.dof_count()];
        let rotation = joint_rotation(joint.kind, v);
        out[i] = match (joint.kind, joint.parent) {
            (JointKind::Root, _) | (_, None) => {
                let t = if joint.kind == JointKind::Root {
                    DVec3::new(v[0], v[1], v[2])
                } else {
                    DVec3::ZERO
                };
                DAffine3::from_mat3_translation(rotation, t + joint.offset)
            }
            (_, Some(p)) => out[p] * DAffine3::from_mat3_translation(rotation, joint.offset),
        };
    }
}

/// exp of a joint's twist at its pose values, in world coordinates at rest (θ folded in): the
/// root as translation then rotation, ball joints as (−r × q, r), hinges as θ(−ω × q, ω), with
/// q the joint's rest position.
fn joint_motion(kind: JointKind, values: &[f64], rest_position: DVec3) -> DAffine3 {
    match kind {
        JointKind::Root => {
            let translation = DVec3::new(values[0], values[1], values[2]);
            let rotation = DVec3::new(values[3], values[4], values[5]);
            Twist::new(translation, DVec3::ZERO).exp() * Twist::new(DVec3::ZERO, rotation).exp()
        }
        JointKind::Ball => {
            let r = DVec3::new(values[0], values[1], values[2]);
            Twist::new(-r.cross(rest_position), r).exp()
        }
        JointKind::Hinge { axis } => Twist::revolute(axis, rest_position).scaled(values[0]).exp(),
        JointKind::Fixed => DAffine3::IDENTITY,
    }
}

/// Joint-to-world transforms by the product of exponentials. Valid for skeletons whose rest
/// frames are parallel to the world frame (every BVH skeleton); equals [`forward_kinematics`].
pub fn forward_kinematics_poe(skeleton: &Skeleton, pose: &Pose, out: &mut [DAffine3]) {
    let values = pose.values();
    let mut rest = [DVec3::ZERO; MAX_JOINTS];
    let mut motion = [DAffine3::IDENTITY; MAX_JOINTS];
    for (i, joint) in skeleton.joints().iter().enumerate() {
        rest[i] = joint.parent.map_or(DVec3::ZERO, |p| rest[p]) + joint.offset;
        let v = &values[joint.dof_start..joint.dof_start + joint.kind.dof_count()];
        // motion[i] = exp(ξ̂_root) ∏ exp(θ ξ̂) along the chain down to joint i.
        let own = joint_motion(joint.kind, v, rest[i]);
        motion[i] = joint.parent.map_or(own, |p| motion[p] * own);
        out[i] = motion[i] * DAffine3::from_translation(rest[i]);
    }
}

/// The unit twist of every DoF in the rest pose, world coordinates, written to `out` in
/// pose-vector order: root translations along x, y, z, root rotations about x, y, z through
/// the root, a ball joint's rotations about x, y, z through its rest position, a hinge's
/// rotation about its axis.
pub fn rest_twists(skeleton: &Skeleton, out: &mut [Twist]) {
    let mut rest = [DVec3::ZERO; MAX_JOINTS];
    for (i, joint) in skeleton.joints().iter().enumerate() {
        rest[i] = joint.parent.map_or(DVec3::ZERO, |p| rest[p]) + joint.offset;
        let s = joint.dof_start;
        match joint.kind {
            JointKind::Root => {
                for (k, axis) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
                    out[s + k] = Twist::prismatic(axis);
                    out[s + 3 + k] = Twist::revolute(axis, rest[i]);
                }
            }
            JointKind::Ball => {
                for (k, axis) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
                    out[s + k] = Twist::revolute(axis, rest[i]);
                }
            }
            JointKind::Hinge { axis } => out[s] = Twist::revolute(axis, rest[i]),
            JointKind::Fixed => {}
        }
    }
}
