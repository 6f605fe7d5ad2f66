//! The body model's adjustable dimensions (segment lengths, radii, hip and shoulder widths):
//! reading and setting each one in place (no allocation, so actor calibration can change the
//! model inside the real-time loop), and how a point on the body moves when one changes.
//!
//! A length scales its segment as a rig file's `subject.segment.NAME.length` does
//! ([`BodyModel::apply_override`]): the offsets of the segment's child joints and the segment's
//! own shapes, about the segment's joint; except that the torso's length here is the neck
//! joint's height above the chest alone, and the shoulders have a height and a width of their
//! own. Widths are the lateral distances between the two hip joints and between the two
//! shoulder joints.

use super::humanoid::BodyModel;
use super::shapes::{BodyPart, ShapeKind};
use super::MAX_JOINTS;
use glam::{DAffine3, DVec3};

/// One adjustable dimension of the body, metres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dimension {
    /// A segment's length (joint to child joint; the head: neck joint to crown).
    Length(BodyPart),
    /// A segment's radius (capsules and spheres).
    Radius(BodyPart),
    /// Lateral distance between the hip joints.
    HipWidth,
    /// Lateral distance between the shoulder joints.
    ShoulderWidth,
    /// Height of the shoulder joints above the chest joint.
    ShoulderHeight,
}

/// Number of entries of [`DIMENSIONS`].
pub const DIMENSION_COUNT: usize = 16;

/// The dimensions actor calibration estimates, in report order. Feet and hands are left as the
/// rig file sets them (a few pixels in any view), and the head's radius (its sphere and the
/// neck share the part).
pub const DIMENSIONS: [Dimension; DIMENSION_COUNT] = [
    Dimension::Length(BodyPart::Pelvis),
    Dimension::Length(BodyPart::Torso),
    Dimension::Length(BodyPart::Head),
    Dimension::Length(BodyPart::Thigh),
    Dimension::Length(BodyPart::Shank),
    Dimension::Length(BodyPart::UpperArm),
    Dimension::Length(BodyPart::Forearm),
    Dimension::Radius(BodyPart::Pelvis),
    Dimension::Radius(BodyPart::Torso),
    Dimension::Radius(BodyPart::Thigh),
    Dimension::Radius(BodyPart::Shank),
    Dimension::Radius(BodyPart::UpperArm),
    Dimension::Radius(BodyPart::Forearm),
    Dimension::HipWidth,
    Dimension::ShoulderWidth,
    Dimension::ShoulderHeight,
];

impl Dimension {
    /// The name used in reports: `SEGMENT.length`, `SEGMENT.radius`, `hips.width`,
    /// `shoulders.width`.
    pub fn name(self) -> &'static str {
        use BodyPart as P;
        match self {
            Dimension::Length(p) => match p {
                P::Pelvis => "pelvis.length",
                P::Torso => "torso.length",
                P::Head => "head.length",
                P::Thigh => "thigh.length",
                P::Shank => "shank.length",
                P::Foot => "foot.length",
                P::UpperArm => "upper_arm.length",
                P::Forearm => "forearm.length",
                P::Hand => "hand.length",
            },
            Dimension::Radius(p) => match p {
                P::Pelvis => "pelvis.radius",
                P::Torso => "torso.radius",
                P::Head => "head.radius",
                P::Thigh => "thigh.radius",
                P::Shank => "shank.radius",
                P::Foot => "foot.radius",
                P::UpperArm => "upper_arm.radius",
                P::Forearm => "forearm.radius",
                P::Hand => "hand.radius",
            },
            Dimension::HipWidth => "hips.width",
            Dimension::ShoulderWidth => "shoulders.width",
            Dimension::ShoulderHeight => "shoulders.height",
        }
    }

    /// The rig-file segment whose `pin` freezes this dimension (widths belong to the pelvis
    /// and the torso).
    pub fn segment(self) -> BodyPart {
        match self {
            Dimension::Length(p) | Dimension::Radius(p) => p,
            Dimension::HipWidth => BodyPart::Pelvis,
            Dimension::ShoulderWidth | Dimension::ShoulderHeight => BodyPart::Torso,
        }
    }
}

/// The joints whose offsets a segment's length scales.
pub(crate) fn segment_children(part: BodyPart) -> &'static [&'static str] {
    match part {
        BodyPart::Pelvis => &["chest"],
        BodyPart::Torso => &["neck", "right_shoulder", "left_shoulder"],
        BodyPart::Thigh => &["right_knee", "left_knee"],
        BodyPart::Shank => &["right_ankle", "left_ankle"],
        BodyPart::UpperArm => &["right_elbow", "left_elbow"],
        BodyPart::Forearm => &["right_wrist", "left_wrist"],
        BodyPart::Head | BodyPart::Foot | BodyPart::Hand => &[],
    }
}

/// The joints a [`Dimension::Length`] moves: the segment's children, except that the torso's
/// length is the neck's height alone (the shoulders have [`Dimension::ShoulderHeight`] and
/// [`Dimension::ShoulderWidth`]: a person's neck and shoulders are not one rigid scale).
fn length_children(part: BodyPart) -> &'static [&'static str] {
    match part {
        BodyPart::Torso => &["neck"],
        _ => segment_children(part),
    }
}

/// The pair of joints a width or height moves.
fn width_joints(d: Dimension) -> &'static [&'static str] {
    match d {
        Dimension::HipWidth => &["right_hip", "left_hip"],
        Dimension::ShoulderWidth | Dimension::ShoulderHeight => {
            &["right_shoulder", "left_shoulder"]
        }
        _ => &[],
    }
}

/// Closest point to `p` on the segment a–b.
fn closest_on_segment(p: DVec3, a: DVec3, b: DVec3) -> DVec3 {
    let ab = b - a;
    let t = if ab.length_squared() > 1e-18 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    a + ab * t
}

impl BodyModel {
    /// The current value of `d`, metres (0 when the model lacks the part).
    pub fn dimension(&self, d: Dimension) -> f64 {
        match d {
            Dimension::Length(part) => self.segment_length(part),
            Dimension::Radius(part) => self
                .shapes
                .iter()
                .filter(|s| s.part == part)
                .find_map(|s| match s.kind {
                    ShapeKind::Capsule { radius, .. } | ShapeKind::Sphere { radius, .. } => {
                        Some(radius)
                    }
                    ShapeKind::Box { .. } => None,
                })
                .unwrap_or(0.0),
            Dimension::ShoulderHeight => {
                let sk = &self.skeleton;
                width_joints(d)
                    .first()
                    .and_then(|n| sk.joint_index(n))
                    .map_or(0.0, |j| sk.joints()[j].offset.y)
            }
            Dimension::HipWidth | Dimension::ShoulderWidth => {
                let sk = &self.skeleton;
                let z = |name: &str| sk.joint_index(name).map(|j| sk.joints()[j].offset.z);
                match width_joints(d) {
                    [r, l] => match (z(r), z(l)) {
                        (Some(a), Some(b)) => (a - b).abs(),
                        _ => 0.0,
                    },
                    _ => 0.0,
                }
            }
        }
    }

    /// Sets `d` to `value` metres in place (a non-finite or non-positive value, or a model
    /// without the part, changes nothing). Allocates nothing.
    pub fn set_dimension(&mut self, d: Dimension, value: f64) {
        if !(value.is_finite() && value > 0.0) {
            return;
        }
        match d {
            Dimension::Length(part) => self.set_length(part, value),
            Dimension::Radius(part) => {
                for shape in self.shapes.iter_mut().filter(|s| s.part == part) {
                    if let ShapeKind::Capsule { radius, .. } | ShapeKind::Sphere { radius, .. } =
                        &mut shape.kind
                    {
                        *radius = value;
                    }
                }
            }
            Dimension::HipWidth | Dimension::ShoulderWidth | Dimension::ShoulderHeight => {
                for name in width_joints(d) {
                    if let Some(j) = self.skeleton.joint_index(name) {
                        let offset = &mut self.skeleton.joints_mut()[j].offset;
                        if d == Dimension::ShoulderHeight {
                            offset.y = value;
                        } else {
                            offset.z = offset.z.signum() * value / 2.0;
                        }
                    }
                }
            }
        }
    }

    fn set_length(&mut self, part: BodyPart, length: f64) {
        let current = self.segment_length(part);
        if current <= 1e-9 {
            return;
        }
        let f = length / current;
        for child in length_children(part) {
            if let Some(i) = self.skeleton.joint_index(child) {
                self.skeleton.joints_mut()[i].offset *= f;
            }
        }
        self.scale_part_shapes(part, f, length);
    }

    /// For each joint, the bit set of joints at or below it (bit k: joint k is the joint itself
    /// or one of its descendants).
    pub fn subtrees(&self) -> [u32; MAX_JOINTS] {
        let mut below = [0u32; MAX_JOINTS];
        let joints = self.skeleton.joints();
        for (k, _) in joints.iter().enumerate().take(MAX_JOINTS) {
            let mut j = Some(k);
            while let Some(i) = j {
                below[i] |= 1 << k;
                j = joints[i].parent;
            }
        }
        below
    }
}

/// How points on the body move when each of [`DIMENSIONS`] changes, at one pose: the motion a
/// dimension gives every point carried by a joint (through the offsets of the joints above it),
/// computed once per pose, and the motion of points on the dimension's own shapes.
#[derive(Debug, Clone)]
pub struct DimensionMotion {
    /// Per dimension and joint: world motion of a point attached to the joint, metres per
    /// metre, from the offsets the dimension scales.
    carry: [[DVec3; MAX_JOINTS]; DIMENSION_COUNT],
    /// Per dimension, its current value (metres).
    values: [f64; DIMENSION_COUNT],
}

impl Default for DimensionMotion {
    fn default() -> Self {
        DimensionMotion {
            carry: [[DVec3::ZERO; MAX_JOINTS]; DIMENSION_COUNT],
            values: [0.0; DIMENSION_COUNT],
        }
    }
}

impl DimensionMotion {
    /// Recomputes the joint motions for `model` at the joint transforms `transforms` (its
    /// forward kinematics at the pose). Allocates nothing.
    pub fn update(&mut self, model: &BodyModel, transforms: &[DAffine3; MAX_JOINTS]) {
        let sk = &model.skeleton;
        let joints = sk.joints();
        let subtrees = model.subtrees();
        for (k, &d) in DIMENSIONS.iter().enumerate() {
            self.values[k] = model.dimension(d);
            self.carry[k] = [DVec3::ZERO; MAX_JOINTS];
            let mut add = |top: usize, v: DVec3| {
                for (j, c) in self.carry[k].iter_mut().enumerate() {
                    if subtrees[top.min(MAX_JOINTS - 1)] & (1 << j) != 0 {
                        *c += v;
                    }
                }
            };
            match d {
                Dimension::Length(part) => {
                    let length = self.values[k];
                    if length <= 1e-9 {
                        continue;
                    }
                    for child in length_children(part) {
                        let Some(c) = sk.joint_index(child) else {
                            continue;
                        };
                        let Some(parent) = joints[c].parent else {
                            continue;
                        };
                        add(c, transforms[parent].matrix3 * joints[c].offset / length);
                    }
                }
                Dimension::Radius(_) => {}
                Dimension::HipWidth | Dimension::ShoulderWidth | Dimension::ShoulderHeight => {
                    for name in width_joints(d) {
                        let Some(j) = sk.joint_index(name) else {
                            continue;
                        };
                        let Some(parent) = joints[j].parent else {
                            continue;
                        };
                        let local = if d == Dimension::ShoulderHeight {
                            DVec3::Y
                        } else {
                            DVec3::new(0.0, 0.0, 0.5 * joints[j].offset.z.signum())
                        };
                        add(j, transforms[parent].matrix3 * local);
                    }
                }
            }
        }
    }

    /// How the point `world` on shape `shape` (index into the model's shapes) with outward
    /// surface normal `outward` moves per metre of dimension `k` (index into [`DIMENSIONS`]),
    /// world metres per metre, at the transforms of the last [`update`](Self::update).
    pub fn point(
        &self,
        model: &BodyModel,
        transforms: &[DAffine3; MAX_JOINTS],
        k: usize,
        shape: usize,
        world: DVec3,
        outward: DVec3,
    ) -> DVec3 {
        let (Some(s), Some(&d)) = (model.shapes.get(shape), DIMENSIONS.get(k)) else {
            return DVec3::ZERO;
        };
        let joint = s.joint.min(MAX_JOINTS - 1);
        let carried = self.carry[k][joint];
        match d {
            Dimension::Length(part) if s.part == part => {
                let length = self.values[k];
                if length <= 1e-9 {
                    return carried;
                }
                let t = &transforms[joint];
                let d_local = match s.kind {
                    ShapeKind::Capsule { a, b, .. } => {
                        let local = t.inverse().transform_point3(world);
                        closest_on_segment(local, a, b) / length
                    }
                    ShapeKind::Sphere { .. } if part == BodyPart::Head => DVec3::Y,
                    ShapeKind::Sphere { .. } if part == BodyPart::Hand => {
                        t.matrix3.transpose() * outward * 0.5
                    }
                    ShapeKind::Sphere { centre, .. } => centre / length,
                    ShapeKind::Box { .. } => {
                        let local = t.inverse().transform_point3(world);
                        DVec3::new(local.x / length, 0.0, 0.0)
                    }
                };
                carried + t.matrix3 * d_local
            }
            Dimension::Radius(part) if s.part == part => match s.kind {
                ShapeKind::Capsule { .. } | ShapeKind::Sphere { .. } => outward,
                ShapeKind::Box { .. } => DVec3::ZERO,
            },
            _ => carried,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::kinematics::forward_kinematics;
    use crate::body::{humanoid, Pose};

    fn model() -> BodyModel {
        humanoid(&rig_config::default_rig().unwrap().subject).unwrap()
    }

    /// A pose with every joint bent a little, so no derivative is axis-aligned by accident.
    fn bent(model: &BodyModel) -> Pose {
        let mut pose = Pose::zero(&model.skeleton);
        for (k, v) in pose.values_mut()[..model.skeleton.dof_count()]
            .iter_mut()
            .enumerate()
        {
            *v = 0.15 * ((k as f64) * 1.7).sin();
        }
        pose.values_mut()[..3].copy_from_slice(&[0.3, 0.9, -0.2]);
        pose.clamp_to_limits(&model.skeleton);
        pose
    }

    #[test]
    fn setting_a_dimension_reads_back_and_leaves_the_rest() {
        for d in DIMENSIONS {
            let mut m = model();
            let before: Vec<f64> = DIMENSIONS.iter().map(|&e| m.dimension(e)).collect();
            let target = before[DIMENSIONS.iter().position(|&e| e == d).unwrap()] * 1.13;
            m.set_dimension(d, target);
            for (k, &e) in DIMENSIONS.iter().enumerate() {
                let expected = if e == d { target } else { before[k] };
                assert!(
                    (m.dimension(e) - expected).abs() < 1e-9,
                    "{} after setting {}: {} (expected {expected})",
                    e.name(),
                    d.name(),
                    m.dimension(e)
                );
            }
        }
    }

    /// The analytic derivative of every shape's surface points matches a finite difference of
    /// the model itself (the derivative and the setter describe the same change).
    #[test]
    fn point_derivatives_match_finite_differences() {
        let base = model();
        let pose = bent(&base);
        let mut transforms = [DAffine3::IDENTITY; MAX_JOINTS];
        forward_kinematics(&base.skeleton, &pose, &mut transforms);
        let mut motion = DimensionMotion::default();
        motion.update(&base, &transforms);
        let h = 1e-6;
        for (dk, d) in DIMENSIONS.into_iter().enumerate() {
            let mut moved = base.clone();
            moved.set_dimension(d, base.dimension(d) + h);
            let mut moved_t = [DAffine3::IDENTITY; MAX_JOINTS];
            forward_kinematics(&moved.skeleton, &pose, &mut moved_t);
            for (k, s) in base.shapes.iter().enumerate() {
                // A surface point of the shape in its joint frame, and its outward normal.
                let (local, normal) = match s.kind {
                    ShapeKind::Capsule { a, b, radius } => {
                        let n = (b - a).normalize().any_orthonormal_vector();
                        ((a * 0.7 + b * 0.3) + n * radius, n)
                    }
                    ShapeKind::Sphere { centre, radius } => {
                        let n = DVec3::new(0.3, -0.5, 0.81).normalize();
                        (centre + n * radius, n)
                    }
                    ShapeKind::Box { .. } => continue,
                };
                let t = transforms[s.joint];
                let world = t.transform_point3(local);
                let outward = t.matrix3 * normal;
                // The same material point on the changed model: same axial fraction, same
                // direction from the axis.
                let moved_local = match (s.kind, moved.shapes[k].kind) {
                    (
                        ShapeKind::Capsule { a, b, radius },
                        ShapeKind::Capsule {
                            a: a2,
                            b: b2,
                            radius: r2,
                        },
                    ) => {
                        let n = (b - a).normalize().any_orthonormal_vector();
                        debug_assert!(radius > 0.0);
                        (a2 * 0.7 + b2 * 0.3) + n * r2
                    }
                    (
                        ShapeKind::Sphere { .. },
                        ShapeKind::Sphere {
                            centre: c2,
                            radius: r2,
                        },
                    ) => c2 + normal * r2,
                    _ => continue,
                };
                let numeric = (moved_t[s.joint].transform_point3(moved_local) - world) / h;
                let analytic = motion.point(&base, &transforms, dk, k, world, outward);
                assert!(
                    (numeric - analytic).length() < 1e-4,
                    "{} on shape {k} ({:?}): numeric {numeric}, analytic {analytic}",
                    d.name(),
                    s.part
                );
            }
        }
    }
}
