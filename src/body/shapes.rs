//! Body shapes: capsules, spheres and boxes rigidly attached to joint frames, and their
//! placement in the world at a pose.

use glam::{DAffine3, DMat3, DVec3};

/// Which part of the body a shape is (used for per-segment overrides and reports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BodyPart {
    /// Pelvis sphere (root).
    Pelvis,
    /// Torso sphere (chest).
    Torso,
    /// Head sphere (neck).
    Head,
    /// Thigh capsule (hip).
    Thigh,
    /// Shank capsule (knee).
    Shank,
    /// Foot box (ankle).
    Foot,
    /// Upper-arm capsule (shoulder).
    UpperArm,
    /// Forearm capsule (elbow).
    Forearm,
    /// Hand sphere (wrist).
    Hand,
}

impl BodyPart {
    /// Every body part, in the order of the rig file's segment list.
    pub const ALL: [BodyPart; 9] = [
        BodyPart::Pelvis,
        BodyPart::Torso,
        BodyPart::Head,
        BodyPart::Thigh,
        BodyPart::Shank,
        BodyPart::Foot,
        BodyPart::UpperArm,
        BodyPart::Forearm,
        BodyPart::Hand,
    ];

    /// True for the parts a person's skin usually shows (the head, forearms and hands): the
    /// tracker matches their outlines to the skin seen inside the silhouette.
    pub fn is_skin(self) -> bool {
        matches!(self, BodyPart::Head | BodyPart::Forearm | BodyPart::Hand)
    }

    /// The segment name used in the rig file's `subject.segment` tables.
    pub fn segment_name(self) -> &'static str {
        match self {
            BodyPart::Pelvis => "pelvis",
            BodyPart::Torso => "torso",
            BodyPart::Head => "head",
            BodyPart::Thigh => "thigh",
            BodyPart::Shank => "shank",
            BodyPart::Foot => "foot",
            BodyPart::UpperArm => "upper_arm",
            BodyPart::Forearm => "forearm",
            BodyPart::Hand => "hand",
        }
    }
}

/// The geometry of a shape, in its joint's frame (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeKind {
    /// All points within `radius` of the segment a–b.
    Capsule {
        /// First hemisphere centre.
        a: DVec3,
        /// Second hemisphere centre.
        b: DVec3,
        /// Radius, metres.
        radius: f64,
    },
    /// A ball.
    Sphere {
        /// Centre.
        centre: DVec3,
        /// Radius, metres.
        radius: f64,
    },
    /// An axis-aligned box in the joint frame.
    Box {
        /// Centre.
        centre: DVec3,
        /// Half the edge lengths along x, y, z.
        half_extents: DVec3,
    },
}

/// A shape attached to a joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    /// Index of the joint whose frame carries the shape.
    pub joint: usize,
    /// Which body part it is.
    pub part: BodyPart,
    /// Geometry in the joint frame.
    pub kind: ShapeKind,
}

/// A shape placed in the world at some pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedShape {
    /// Which body part it is.
    pub part: BodyPart,
    /// The joint frame carrying it.
    pub joint: usize,
    /// Geometry in world coordinates (a box keeps its orientation in `rotation`).
    pub kind: ShapeKind,
    /// The world orientation of the shape's frame (needed for boxes).
    pub rotation: DMat3,
}

impl Shape {
    /// Places the shape with its joint's world transform.
    pub fn placed(&self, joint_to_world: &DAffine3) -> PlacedShape {
        let kind = match self.kind {
            ShapeKind::Capsule { a, b, radius } => ShapeKind::Capsule {
                a: joint_to_world.transform_point3(a),
                b: joint_to_world.transform_point3(b),
                radius,
            },
            ShapeKind::Sphere { centre, radius } => ShapeKind::Sphere {
                centre: joint_to_world.transform_point3(centre),
                radius,
            },
            ShapeKind::Box {
                centre,
                half_extents,
            } => ShapeKind::Box {
                centre: joint_to_world.transform_point3(centre),
                half_extents,
            },
        };
        PlacedShape {
            part: self.part,
            joint: self.joint,
            kind,
            rotation: joint_to_world.matrix3,
        }
    }
}

impl PlacedShape {
    /// True when world point `p` is inside the shape.
    pub fn contains(&self, p: DVec3) -> bool {
        match self.kind {
            ShapeKind::Capsule { a, b, radius } => {
                let ab = b - a;
                let t = ((p - a).dot(ab) / ab.length_squared().max(1e-18)).clamp(0.0, 1.0);
                (p - (a + ab * t)).length_squared() <= radius * radius
            }
            ShapeKind::Sphere { centre, radius } => {
                (p - centre).length_squared() <= radius * radius
            }
            ShapeKind::Box {
                centre,
                half_extents,
            } => {
                let local = self.rotation.transpose() * (p - centre);
                local.abs().cmple(half_extents).all()
            }
        }
    }

    /// The lowest world y of the shape, metres (for floor contact).
    pub fn lowest_y(&self) -> f64 {
        match self.kind {
            ShapeKind::Capsule { a, b, radius } => a.y.min(b.y) - radius,
            ShapeKind::Sphere { centre, radius } => centre.y - radius,
            ShapeKind::Box {
                centre,
                half_extents,
            } => {
                // Half the projection of the box onto y.
                let r = self.rotation;
                let reach = half_extents.x * r.x_axis.y.abs()
                    + half_extents.y * r.y_axis.y.abs()
                    + half_extents.z * r.z_axis.y.abs();
                centre.y - reach
            }
        }
    }

    /// The highest world y of the shape, metres.
    pub fn highest_y(&self) -> f64 {
        match self.kind {
            ShapeKind::Capsule { a, b, radius } => a.y.max(b.y) + radius,
            ShapeKind::Sphere { centre, radius } => centre.y + radius,
            ShapeKind::Box { centre, .. } => 2.0 * centre.y - self.lowest_y(),
        }
    }
}
