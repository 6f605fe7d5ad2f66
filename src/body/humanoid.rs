//! The default humanoid: the 15-joint DeepMimic skeleton of the shared motion clips
//! (`../shared/data/motions/README.md`) with its body shapes, scaled to the rig's subject.
//!
//! DoF layout (34 values): `root_tx root_ty root_tz` (m), `root_rx root_ry root_rz` (rotation
//! vector, rad), then per joint in tree order: chest, neck, right_shoulder (ball, `_x _y _z`
//! rotation-vector components, rad), right_elbow (hinge about local z, rad, flexion positive),
//! left_shoulder, left_elbow, right_hip, right_knee (hinge about local z, flexion negative),
//! right_ankle, left_hip, left_knee, left_ankle. The wrists are fixed joints carrying the hands.

use super::dimensions::segment_children;
use super::kinematics::forward_kinematics;
use super::pose::Pose;
use super::shapes::{BodyPart, PlacedShape, Shape, ShapeKind};
use super::skeleton::{Joint, JointKind, Skeleton, SkeletonError, MAX_JOINTS};
use glam::{DAffine3, DVec3};
use rig_config::{BodyTemplate, SegmentOverride, Subject};

const UNLIMITED: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);

/// A skeleton with its body shapes: what the tracker fits and the simulator renders.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyModel {
    /// The joint tree.
    pub skeleton: Skeleton,
    /// The shapes, each rigid in a joint frame.
    pub shapes: Vec<Shape>,
}

/// Why the humanoid could not be built for a subject.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HumanoidError {
    /// The joint table is inconsistent (a programming error, reported rather than panicking).
    #[error("the humanoid skeleton is inconsistent: {0}")]
    Skeleton(#[from] SkeletonError),
    /// The MakeHuman template could not be built from the embedded body.
    #[error("the MakeHuman body template: {0} (or set subject.template = \"deepmimic\")")]
    Template(String),
    /// A dimension is not a positive finite number of metres.
    #[error("subject: {what} must be a positive number of metres (got {value})")]
    BadDimension {
        /// Which dimension.
        what: String,
        /// The value given.
        value: f64,
    },
}

/// One row of the DeepMimic joint table: name, parent, offset (cm), kind, limits (rad).
struct JointRow {
    name: &'static str,
    parent: Option<&'static str>,
    offset_cm: [f64; 3],
    kind: JointKind,
    limits: [(f64, f64); 3],
}

/// The elbows' flexion limit, rad (the character file's is 3.14): a real elbow stops near
/// 150°, and a model elbow folded further hides its forearm in the upper arm's outline, where
/// nothing in the silhouettes unfolds it again (the clips bend theirs to 2.05 at most).
const ELBOW_FLEXION_MAX: f64 = 2.6;

/// Shoulders exceed the character file's limits by up to 0.4 rad in the clips; widen them.
const SHOULDER_MARGIN: f64 = 0.5;

// The character file writes its limits as 3.14, not π; they are copied verbatim.
#[allow(clippy::approx_constant)]
fn joint_table() -> Vec<JointRow> {
    let hinge_z = JointKind::Hinge { axis: DVec3::Z };
    let ball = JointKind::Ball;
    let m = SHOULDER_MARGIN;
    let row = |name, parent, offset_cm, kind, limits| JointRow {
        name,
        parent,
        offset_cm,
        kind,
        limits,
    };
    vec![
        row(
            "root",
            None,
            [0.0, 0.0, 0.0],
            JointKind::Root,
            [UNLIMITED; 3],
        ),
        row(
            "chest",
            Some("root"),
            [0.0, 23.6151, 0.0],
            ball,
            [(-1.2, 1.2); 3],
        ),
        row(
            "neck",
            Some("chest"),
            [0.0, 22.3894, 0.0],
            ball,
            [(-1.0, 1.0); 3],
        ),
        row(
            "right_shoulder",
            Some("chest"),
            [-2.405, 24.35, 18.311],
            ball,
            [
                (-3.14 - m, 0.5 + m),
                (-1.5 - m, 1.5 + m),
                (-0.7 - m, 3.14 + m),
            ],
        ),
        row(
            "right_elbow",
            Some("right_shoulder"),
            [0.0, -27.4788, 0.0],
            hinge_z,
            [(0.0, ELBOW_FLEXION_MAX), UNLIMITED, UNLIMITED],
        ),
        row(
            "right_wrist",
            Some("right_elbow"),
            [0.0, -25.8947, 0.0],
            JointKind::Fixed,
            [UNLIMITED; 3],
        ),
        row(
            "left_shoulder",
            Some("chest"),
            [-2.405, 24.35, -18.311],
            ball,
            [
                (-0.5 - m, 3.14 + m),
                (-1.5 - m, 1.5 + m),
                (-0.7 - m, 3.14 + m),
            ],
        ),
        row(
            "left_elbow",
            Some("left_shoulder"),
            [0.0, -27.4788, 0.0],
            hinge_z,
            [(0.0, ELBOW_FLEXION_MAX), UNLIMITED, UNLIMITED],
        ),
        row(
            "left_wrist",
            Some("left_elbow"),
            [0.0, -25.8947, 0.0],
            JointKind::Fixed,
            [UNLIMITED; 3],
        ),
        row(
            "right_hip",
            Some("root"),
            [0.0, 0.0, 8.4887],
            ball,
            [(-1.2, 1.2), (-1.0, 1.0), (-1.57, 2.57)],
        ),
        row(
            "right_knee",
            Some("right_hip"),
            [0.0, -42.1546, 0.0],
            hinge_z,
            [(-3.14, 0.0), UNLIMITED, UNLIMITED],
        ),
        row(
            "right_ankle",
            Some("right_knee"),
            [0.0, -40.987, 0.0],
            ball,
            [(-1.0, 1.0), (-1.0, 1.0), (-1.57, 1.57)],
        ),
        row(
            "left_hip",
            Some("root"),
            [0.0, 0.0, -8.4887],
            ball,
            [(-1.2, 1.2), (-1.0, 1.0), (-1.57, 2.57)],
        ),
        row(
            "left_knee",
            Some("left_hip"),
            [0.0, -42.1546, 0.0],
            hinge_z,
            [(-3.14, 0.0), UNLIMITED, UNLIMITED],
        ),
        row(
            "left_ankle",
            Some("left_knee"),
            [0.0, -40.987, 0.0],
            ball,
            [(-1.0, 1.0), (-1.0, 1.0), (-1.57, 1.57)],
        ),
    ]
}

/// DeepMimic body shapes: (joint, part, kind) in metres.
fn shape_table() -> Vec<(&'static str, BodyPart, ShapeKind)> {
    let sphere = |y: f64, diameter: f64| ShapeKind::Sphere {
        centre: DVec3::new(0.0, y, 0.0),
        radius: diameter / 2.0,
    };
    // Capsule: Param0 = diameter, Param1 = cylinder length, centred at attach y.
    let capsule = |y: f64, diameter: f64, length: f64| ShapeKind::Capsule {
        a: DVec3::new(0.0, y + length / 2.0, 0.0),
        b: DVec3::new(0.0, y - length / 2.0, 0.0),
        radius: diameter / 2.0,
    };
    let foot = ShapeKind::Box {
        centre: DVec3::new(0.045, -0.0225, 0.0),
        half_extents: DVec3::new(0.177, 0.055, 0.09) / 2.0,
    };
    vec![
        ("root", BodyPart::Pelvis, sphere(0.07, 0.18)),
        ("chest", BodyPart::Torso, sphere(0.12, 0.22)),
        ("neck", BodyPart::Head, sphere(0.175, 0.205)),
        ("right_hip", BodyPart::Thigh, capsule(-0.21, 0.11, 0.3)),
        ("left_hip", BodyPart::Thigh, capsule(-0.21, 0.11, 0.3)),
        ("right_knee", BodyPart::Shank, capsule(-0.2, 0.1, 0.31)),
        ("left_knee", BodyPart::Shank, capsule(-0.2, 0.1, 0.31)),
        ("right_ankle", BodyPart::Foot, foot),
        ("left_ankle", BodyPart::Foot, foot),
        (
            "right_shoulder",
            BodyPart::UpperArm,
            capsule(-0.14, 0.09, 0.18),
        ),
        (
            "left_shoulder",
            BodyPart::UpperArm,
            capsule(-0.14, 0.09, 0.18),
        ),
        (
            "right_elbow",
            BodyPart::Forearm,
            capsule(-0.12, 0.08, 0.135),
        ),
        ("left_elbow", BodyPart::Forearm, capsule(-0.12, 0.08, 0.135)),
        ("right_wrist", BodyPart::Hand, sphere(0.0, 0.08)),
        ("left_wrist", BodyPart::Hand, sphere(0.0, 0.08)),
    ]
}

/// The DeepMimic humanoid at its own size (1.62 m).
pub fn nominal_humanoid() -> Result<BodyModel, HumanoidError> {
    let table = joint_table();
    let mut joints = Vec::with_capacity(table.len());
    for row in &table {
        joints.push(Joint {
            name: row.name.to_string(),
            parent: row
                .parent
                .and_then(|p| table.iter().position(|r| r.name == p)),
            offset: DVec3::from_array(row.offset_cm) / 100.0,
            kind: row.kind,
            limits: row.limits,
            dof_start: 0,
        });
    }
    let skeleton = Skeleton::new(joints)?;
    let shapes = shape_table()
        .into_iter()
        .filter_map(|(joint, part, kind)| {
            skeleton
                .joint_index(joint)
                .map(|joint| Shape { joint, part, kind })
        })
        .collect();
    Ok(BodyModel { skeleton, shapes })
}

/// The tracker's humanoid for `subject`: its template (`subject.template`: the MakeHuman
/// body's proportions and fitted shapes, or DeepMimic's), scaled uniformly to its height, then
/// each `subject.segment` override applied.
pub fn humanoid(subject: &Subject) -> Result<BodyModel, HumanoidError> {
    // The template's own standing height: the MakeHuman body's skin (floor to crown; its
    // fitted shapes stop short of the skin's extremes), DeepMimic's shapes.
    let (mut model, height) = match subject.template {
        BodyTemplate::MakeHuman => (
            crate::human::template::embedded_template()
                .map_err(HumanoidError::Template)?
                .clone(),
            crate::human::template::TEMPLATE_HEIGHT,
        ),
        BodyTemplate::DeepMimic => {
            let model = nominal_humanoid()?;
            let height = model.height();
            (model, height)
        }
    };
    check_dimension("height", subject.height)?;
    let scale = subject.height / height;
    model.scale_uniformly(scale);
    for part in BodyPart::ALL {
        if let Some(o) = subject.segments.get(part.segment_name()) {
            model.apply_override(part, o)?;
        }
    }
    model.add_neck();
    Ok(model)
}

/// Radius of the neck, metres (an adult neck is 10–12 cm across).
const NECK_RADIUS: f64 = 0.05;

fn check_dimension(what: &str, value: f64) -> Result<(), HumanoidError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(HumanoidError::BadDimension {
            what: what.to_string(),
            value,
        })
    }
}

impl BodyModel {
    /// Adds the neck, which the DeepMimic humanoid lacks (its head sphere sits 6–7 cm above
    /// the chest sphere): a capsule in the neck joint's frame from inside the head sphere down
    /// into the chest sphere, part of the head. Derived from the final spheres, so it follows
    /// the subject's sizes. Without it the head's silhouette floated free of the body, which no
    /// person's does, and a distant camera's fast mask removed it as a small blob. Leaves the
    /// model alone if it has no head or chest sphere.
    fn add_neck(&mut self) {
        let Some((neck, head_centre, head_radius)) =
            self.shapes.iter().find_map(|s| match s.kind {
                ShapeKind::Sphere { centre, radius } if s.part == BodyPart::Head => {
                    Some((s.joint, centre, radius))
                }
                _ => None,
            })
        else {
            return;
        };
        // The top of the chest's shapes, in the chest frame.
        let Some(chest) = self.skeleton.joints()[neck].parent else {
            return;
        };
        let chest_top = self
            .shapes
            .iter()
            .filter(|s| s.part == BodyPart::Torso && s.joint == chest)
            .map(|s| match s.kind {
                ShapeKind::Sphere { centre, radius } => centre.y + radius,
                ShapeKind::Capsule { a, b, radius } => a.y.max(b.y) + radius,
                ShapeKind::Box {
                    centre,
                    half_extents,
                } => centre.y + half_extents.y,
            })
            .fold(f64::NEG_INFINITY, f64::max);
        if !chest_top.is_finite() {
            return;
        }
        let joint = &self.skeleton.joints()[neck];
        // The chest's top in the neck frame (the two frames are parallel at rest).
        let chest_top = chest_top - joint.offset.y;
        let top = head_centre.y - 0.5 * head_radius;
        let bottom = chest_top.min(0.0) - 0.02;
        self.shapes.push(Shape {
            joint: neck,
            part: BodyPart::Head,
            kind: ShapeKind::Capsule {
                a: DVec3::new(head_centre.x, top, head_centre.z),
                b: DVec3::new(0.0, bottom, 0.0),
                radius: NECK_RADIUS,
            },
        });
    }

    /// World placement of every shape at `pose`, written into `out` (cleared first; reserve
    /// its capacity once at start-up to keep this allocation-free).
    pub fn place_shapes(&self, pose: &Pose, out: &mut Vec<PlacedShape>) {
        let mut transforms = [DAffine3::IDENTITY; MAX_JOINTS];
        forward_kinematics(&self.skeleton, pose, &mut transforms);
        out.clear();
        out.extend(self.shapes.iter().map(|s| s.placed(&transforms[s.joint])));
    }

    /// Standing height in the rest pose with the feet on the floor: top of the highest
    /// shape minus bottom of the lowest, metres.
    pub fn height(&self) -> f64 {
        let mut placed = Vec::with_capacity(self.shapes.len());
        self.place_shapes(&Pose::zero(&self.skeleton), &mut placed);
        let top = placed
            .iter()
            .map(PlacedShape::highest_y)
            .fold(f64::MIN, f64::max);
        let bottom = placed
            .iter()
            .map(PlacedShape::lowest_y)
            .fold(f64::MAX, f64::min);
        top - bottom
    }

    /// Height of the root above the floor in the rest pose, metres (root_ty of a standing pose).
    pub fn standing_root_height(&self) -> f64 {
        let mut placed = Vec::with_capacity(self.shapes.len());
        self.place_shapes(&Pose::zero(&self.skeleton), &mut placed);
        -placed
            .iter()
            .map(PlacedShape::lowest_y)
            .fold(f64::MAX, f64::min)
    }

    /// Multiplies every offset and shape dimension by `s`.
    pub fn scale_uniformly(&mut self, s: f64) {
        for j in self.skeleton.joints_mut() {
            j.offset *= s;
        }
        for shape in &mut self.shapes {
            shape.kind = match shape.kind {
                ShapeKind::Capsule { a, b, radius } => ShapeKind::Capsule {
                    a: a * s,
                    b: b * s,
                    radius: radius * s,
                },
                ShapeKind::Sphere { centre, radius } => ShapeKind::Sphere {
                    centre: centre * s,
                    radius: radius * s,
                },
                ShapeKind::Box {
                    centre,
                    half_extents,
                } => ShapeKind::Box {
                    centre: centre * s,
                    half_extents: half_extents * s,
                },
            };
        }
    }

    /// The current length of a segment, metres: joint to child joint, or for end segments the
    /// head's neck-to-top distance, the foot's box length, the hand's diameter.
    pub fn segment_length(&self, part: BodyPart) -> f64 {
        if let Some(child) = segment_children(part).first() {
            return self
                .skeleton
                .joint_index(child)
                .map_or(0.0, |i| self.skeleton.joints()[i].offset.length());
        }
        let Some(shape) = self.shapes.iter().find(|s| s.part == part) else {
            return 0.0;
        };
        match shape.kind {
            ShapeKind::Sphere { centre, radius } if part == BodyPart::Head => centre.y + radius,
            ShapeKind::Sphere { radius, .. } => 2.0 * radius,
            ShapeKind::Box { half_extents, .. } => 2.0 * half_extents.x,
            ShapeKind::Capsule { a, b, radius } => (a - b).length() + 2.0 * radius,
        }
    }

    /// Scales the shapes of `part` for its length going to `length` metres by the factor `f`
    /// (about the joint carrying each): capsules along their axis, the hand's sphere in size,
    /// the head's sphere moved to end at `length`, other spheres' centres, a foot box along x.
    pub(crate) fn scale_part_shapes(&mut self, part: BodyPart, f: f64, length: f64) {
        for shape in self.shapes.iter_mut().filter(|s| s.part == part) {
            shape.kind = match shape.kind {
                ShapeKind::Capsule { a, b, radius } => ShapeKind::Capsule {
                    a: a * f,
                    b: b * f,
                    radius,
                },
                ShapeKind::Sphere { centre, radius } if part == BodyPart::Hand => {
                    ShapeKind::Sphere {
                        centre,
                        radius: radius * f,
                    }
                }
                ShapeKind::Sphere { centre, radius } if part == BodyPart::Head => {
                    ShapeKind::Sphere {
                        centre: DVec3::new(centre.x, length - radius, centre.z),
                        radius,
                    }
                }
                ShapeKind::Sphere { centre, radius } => ShapeKind::Sphere {
                    centre: centre * f,
                    radius,
                },
                ShapeKind::Box {
                    centre,
                    half_extents,
                } => ShapeKind::Box {
                    centre: DVec3::new(centre.x * f, centre.y, centre.z),
                    half_extents: DVec3::new(half_extents.x * f, half_extents.y, half_extents.z),
                },
            };
        }
    }

    /// Sets a segment's length and/or radius (metres) from a rig-file override.
    pub fn apply_override(
        &mut self,
        part: BodyPart,
        o: &SegmentOverride,
    ) -> Result<(), HumanoidError> {
        let name = part.segment_name();
        if let Some(length) = o.length {
            check_dimension(&format!("segment.{name}.length"), length)?;
            let f = length / self.segment_length(part).max(1e-9);
            for child in segment_children(part) {
                if let Some(i) = self.skeleton.joint_index(child) {
                    self.skeleton.joints_mut()[i].offset *= f;
                }
            }
            self.scale_part_shapes(part, f, length);
        }
        if let Some(r) = o.radius {
            check_dimension(&format!("segment.{name}.radius"), r)?;
            for shape in self.shapes.iter_mut().filter(|s| s.part == part) {
                match &mut shape.kind {
                    ShapeKind::Capsule { radius, .. } | ShapeKind::Sphere { radius, .. } => {
                        *radius = r
                    }
                    ShapeKind::Box { half_extents, .. } => half_extents.z = r,
                }
            }
        }
        Ok(())
    }
}
