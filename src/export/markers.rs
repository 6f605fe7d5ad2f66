//! The points a lab's software reads: every joint centre of the tracker's skeleton, and two
//! virtual markers on each limb segment's surface at mid-length (`_lat`: on the outer side,
//! `_ant`: in front), placed on the tracker's body model as a marker set would be on a person.

use crate::body::kinematics::forward_kinematics;
use crate::body::{BodyModel, BodyPart, Pose, ShapeKind, MAX_JOINTS};
use firmware_host::PoseStatus;
use glam::{DAffine3, DVec3};

/// A virtual marker: a point fixed in a joint's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Virtual {
    joint: usize,
    local: DVec3,
}

/// The points exported per frame set, with their labels.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerSet {
    labels: Vec<String>,
    joints: usize,
    virtuals: Vec<Virtual>,
}

impl MarkerSet {
    /// The joint centres of `model`'s skeleton (labelled by joint name) and the virtual markers
    /// of its limb capsules.
    pub fn new(model: &BodyModel) -> Self {
        let sk = &model.skeleton;
        let mut labels: Vec<String> = sk.joints().iter().map(|j| j.name.clone()).collect();
        let mut virtuals = Vec::new();
        for shape in &model.shapes {
            let limb = matches!(
                shape.part,
                BodyPart::Thigh | BodyPart::Shank | BodyPart::UpperArm | BodyPart::Forearm
            );
            let ShapeKind::Capsule { a, b, radius } = shape.kind else {
                continue;
            };
            let name = &sk.joints()[shape.joint].name;
            if !limb || labels.iter().any(|l| l == &format!("{name}_lat")) {
                continue;
            }
            // The body's right is +z, its front +x (rest frames are parallel to the world's).
            let outward = if name.starts_with("left") { -1.0 } else { 1.0 };
            let mid = (a + b) * 0.5;
            for (suffix, dir) in [("lat", DVec3::Z * outward), ("ant", DVec3::X)] {
                labels.push(format!("{name}_{suffix}"));
                virtuals.push(Virtual {
                    joint: shape.joint,
                    local: mid + dir * radius,
                });
            }
        }
        MarkerSet {
            labels,
            joints: sk.joints().len().min(MAX_JOINTS),
            virtuals,
        }
    }

    /// The points' labels, in the order [`points`](Self::points) writes them.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// Every point of `pose` on `model`, metres, world frame (y up), into `out` (cleared).
    pub fn points(&self, model: &BodyModel, pose: &Pose, out: &mut Vec<DVec3>) {
        let mut frames = [DAffine3::IDENTITY; MAX_JOINTS];
        forward_kinematics(&model.skeleton, pose, &mut frames);
        out.clear();
        out.extend(frames[..self.joints].iter().map(|f| f.translation));
        out.extend(
            self.virtuals
                .iter()
                .map(|v| frames[v.joint].transform_point3(v.local)),
        );
    }
}

/// A run's markers: per frame set its points (metres, world frame), or `None` when the tracker
/// had no pose (LOST: the points are missing, not zero).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerFrames {
    /// The points' labels.
    pub labels: Vec<String>,
    /// Frame sets per second.
    pub rate: f64,
    /// Per frame set, every point or none.
    pub frames: Vec<Option<Vec<DVec3>>>,
}

impl MarkerFrames {
    /// The markers of `poses` (with each pose's status) tracked on `model` at `rate` per second.
    pub fn of(model: &BodyModel, rate: f64, poses: &[(Pose, PoseStatus)]) -> Self {
        let set = MarkerSet::new(model);
        let frames = poses
            .iter()
            .map(|(pose, status)| {
                (*status != PoseStatus::Lost && pose.is_finite()).then(|| {
                    let mut points = Vec::with_capacity(set.labels().len());
                    set.points(model, pose, &mut points);
                    points
                })
            })
            .collect();
        MarkerFrames {
            labels: set.labels().to_vec(),
            rate,
            frames,
        }
    }
}
