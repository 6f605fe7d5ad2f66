//! The tracker's body template from a person: the MakeHuman body's skeleton (its joint centres
//! as the joint offsets, as [`MeshSubject`] rigs it) and, for each body part, shapes fitted to
//! the skin that part's joint carries, in the joint's rest frame.
//!
//! Fits (documented choices; percentiles trim stray vertices where regions meet):
//! - limbs (thigh, shank, upper arm, forearm) and hands: a capsule along the bone, its axis
//!   through the mean of the part's cross-sections (a thigh's flesh is not centred on the
//!   femur), its radius the mean distance from that axis, its ends at the 3rd and 97th
//!   percentiles along the bone, except the upper arm's top, at its highest skin (the
//!   shoulder's top);
//! - pelvis and chest: two upright capsules side by side (a rounded box: a torso is wider than
//!   deep), radius half the depth, spanning the width and the height between the 3rd and 97th
//!   percentiles;
//! - head: a sphere as wide as the mean of the head's width and depth (2nd to 98th
//!   percentiles of the skin above the chin), its top at the crown; the neck is added from the
//!   head and chest as for the default humanoid;
//! - feet: a box over the 2nd to 98th percentiles in the ankle's frame.
//!
//! The tops matter more than they look: the silhouette's upper edges (the crown, the
//! shoulders) and the soles are what fix the body's height, and a template shorter than the
//! skin there is pulled up as a whole by ICP. With the crown 45 mm and the shoulders 35–40 mm
//! below the skin's (the crown is coarsely meshed, so a vertex percentile cut it off; the
//! deltoid's top is the upper arm's first 3 %), the body tracked from the true pose sat 25 mm
//! above the subject on sim-4cam (BENCHMARKS.md, session 17).

use super::subject::MeshSubject;
use super::HumanError;
use crate::body::kinematics::forward_kinematics;
use crate::body::{BodyModel, BodyPart, Shape, ShapeKind, MAX_JOINTS};
use glam::{DAffine3, DVec3};

/// Head height as a fraction of standing height (the skin above the chin is the head).
const HEAD_FRACTION: f64 = 0.13;

/// Percent of a limb's skin left off at each end along the bone (stray vertices where the
/// regions meet).
const LIMB_TRIM_PERCENT: f64 = 3.0;

/// The p-th percentile (0–100) of `values` (sorted in place); 0 for none.
fn percentile(values: &mut [f64], p: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let k = ((p / 100.0) * (values.len() - 1) as f64).round() as usize;
    values[k.min(values.len() - 1)]
}

/// Per axis, the `lo`-th and `hi`-th percentiles of `points`: the corners of their trimmed box.
fn trimmed_box(points: &[DVec3], lo: f64, hi: f64) -> (DVec3, DVec3) {
    let mut corners = (DVec3::ZERO, DVec3::ZERO);
    let mut v = Vec::with_capacity(points.len());
    for axis in 0..3 {
        v.clear();
        v.extend(points.iter().map(|p| p[axis]));
        corners.0[axis] = percentile(&mut v, lo);
        corners.1[axis] = percentile(&mut v, hi);
    }
    corners
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        0.0
    } else {
        s / n as f64
    }
}

/// A capsule along the joint frame's −y axis fitted to `points` (joint frame), its near end
/// at the `near_percent`-th percentile along the bone, its far end [`LIMB_TRIM_PERCENT`] short
/// of the farthest skin.
fn limb_capsule(points: &[DVec3], near_percent: f64) -> Option<ShapeKind> {
    if points.len() < 20 {
        return None;
    }
    let mut axial: Vec<f64> = points.iter().map(|p| -p.y).collect();
    let (lo, hi) = (
        percentile(&mut axial, near_percent),
        percentile(&mut axial, 100.0 - LIMB_TRIM_PERCENT),
    );
    let (cx, cz) = (
        mean(points.iter().map(|p| p.x)),
        mean(points.iter().map(|p| p.z)),
    );
    let radius = mean(
        points
            .iter()
            .map(|p| ((p.x - cx).powi(2) + (p.z - cz).powi(2)).sqrt()),
    );
    if !(radius.is_finite() && radius > 0.005) {
        return None;
    }
    let (top, bottom) = if hi - lo > 2.0 * radius {
        (lo + radius, hi - radius)
    } else {
        let mid = 0.5 * (lo + hi);
        (mid, mid)
    };
    Some(ShapeKind::Capsule {
        a: DVec3::new(cx, -top, cz),
        b: DVec3::new(cx, -bottom, cz),
        radius,
    })
}

/// Two upright capsules side by side fitted to `points` (joint frame): a torso segment.
fn torso_capsules(points: &[DVec3]) -> Option<[ShapeKind; 2]> {
    if points.len() < 50 {
        return None;
    }
    let (lo, hi) = trimmed_box(points, 3.0, 97.0);
    let (x0, x1, y0, y1, z0, z1) = (lo.x, hi.x, lo.y, hi.y, lo.z, hi.z);
    let radius = 0.5 * (x1 - x0);
    if !(radius.is_finite() && radius > 0.01) {
        return None;
    }
    let cx = 0.5 * (x0 + x1);
    let cz = 0.5 * (z0 + z1);
    let half_gap = (0.5 * (z1 - z0) - radius).max(0.0);
    let (top, bottom) = if y1 - y0 > 2.0 * radius {
        (y1 - radius, y0 + radius)
    } else {
        let mid = 0.5 * (y0 + y1);
        (mid, mid)
    };
    let side = |z: f64| ShapeKind::Capsule {
        a: DVec3::new(cx, top, z),
        b: DVec3::new(cx, bottom, z),
        radius,
    };
    Some([side(cz + half_gap), side(cz - half_gap)])
}

/// A box over the 2nd–98th percentiles of `points` (joint frame).
fn foot_box(points: &[DVec3]) -> Option<ShapeKind> {
    if points.len() < 20 {
        return None;
    }
    let (lo, hi) = trimmed_box(points, 2.0, 98.0);
    let half = (hi - lo) * 0.5;
    (half.min_element() > 0.005).then_some(ShapeKind::Box {
        centre: (lo + hi) * 0.5,
        half_extents: half,
    })
}

/// A sphere for the head (`points` in the joint frame, y up): radius the mean of the trimmed
/// box's half width and half depth, centred in that box, its top at the highest point (the
/// crown: see the module's notes).
fn head_sphere(points: &[DVec3]) -> Option<ShapeKind> {
    if points.len() < 20 {
        return None;
    }
    let (lo, hi) = trimmed_box(points, 2.0, 98.0);
    let radius = 0.25 * ((hi.x - lo.x) + (hi.z - lo.z));
    let crown = points.iter().map(|p| p.y).fold(f64::MIN, f64::max);
    let mut centre = (lo + hi) * 0.5;
    centre.y = crown - radius;
    (radius > 0.01).then_some(ShapeKind::Sphere { centre, radius })
}

/// The tracker's template fitted to `subject` (at the subject's size): its skeleton, and shapes
/// fitted to its skin (see the module's notes). The neck is not added (the humanoid adds it
/// after the rig file's overrides).
pub fn fitted_template(subject: &MeshSubject) -> Result<BodyModel, HumanError> {
    let mut model = subject.body.clone();
    let sk = &model.skeleton;
    let mut frames = [DAffine3::IDENTITY; MAX_JOINTS];
    forward_kinematics(sk, subject.bind_pose(), &mut frames);
    let joints = sk.joints().len().min(MAX_JOINTS);
    let inverse: Vec<DAffine3> = frames[..joints].iter().map(|f| f.inverse()).collect();
    // Each vertex in the rest frame of the joint that carries most of it.
    let mut by_joint: Vec<Vec<DVec3>> = vec![Vec::new(); joints];
    let bind = subject.bind_vertices();
    for (v, p) in bind.iter().enumerate() {
        let j = (0..joints)
            .max_by(|&a, &b| subject.weight(v, a).total_cmp(&subject.weight(v, b)))
            .unwrap_or(0);
        by_joint[j].push(inverse[j].transform_point3(p.as_dvec3()));
    }
    let top = bind.iter().map(|p| f64::from(p.y)).fold(f64::MIN, f64::max);
    let lo = bind.iter().map(|p| f64::from(p.y)).fold(f64::MAX, f64::min);
    let chin = top - HEAD_FRACTION * (top - lo);
    let index = |name: &str| {
        sk.joint_index(name)
            .ok_or_else(|| HumanError::Asset(format!("the humanoid has no joint {name}")))
    };
    let mut shapes = Vec::new();
    let missing =
        |what: &str| HumanError::Asset(format!("too few skin vertices to fit the {what}"));
    for (name, part) in [("root", BodyPart::Pelvis), ("chest", BodyPart::Torso)] {
        let j = index(name)?;
        let kinds = torso_capsules(&by_joint[j]).ok_or_else(|| missing(name))?;
        shapes.extend(kinds.map(|kind| Shape {
            joint: j,
            part,
            kind,
        }));
    }
    {
        let j = index("neck")?;
        let y_chin = chin - frames[j].translation.y;
        let head: Vec<DVec3> = by_joint[j]
            .iter()
            .copied()
            .filter(|p| p.y > y_chin)
            .collect();
        shapes.push(Shape {
            joint: j,
            part: BodyPart::Head,
            kind: head_sphere(&head).ok_or_else(|| missing("head"))?,
        });
    }
    for (names, part) in [
        (["right_hip", "left_hip"], BodyPart::Thigh),
        (["right_knee", "left_knee"], BodyPart::Shank),
        (["right_shoulder", "left_shoulder"], BodyPart::UpperArm),
        (["right_elbow", "left_elbow"], BodyPart::Forearm),
        (["right_wrist", "left_wrist"], BodyPart::Hand),
    ] {
        for name in names {
            let j = index(name)?;
            // The shoulder's top is an upper edge of the silhouette (see the module's notes).
            let near = if part == BodyPart::UpperArm {
                0.0
            } else {
                LIMB_TRIM_PERCENT
            };
            let kind = limb_capsule(&by_joint[j], near).ok_or_else(|| missing(name))?;
            shapes.push(Shape {
                joint: j,
                part,
                kind,
            });
        }
    }
    for name in ["right_ankle", "left_ankle"] {
        let j = index(name)?;
        let kind = foot_box(&by_joint[j]).ok_or_else(|| missing(name))?;
        shapes.push(Shape {
            joint: j,
            part: BodyPart::Foot,
            kind,
        });
    }
    model.shapes = shapes;
    Ok(model)
}

/// Height the embedded body is built at for the template, metres (the humanoid scales it to
/// the subject's height afterwards).
pub const TEMPLATE_HEIGHT: f64 = 1.7;

/// The template fitted to the embedded MakeHuman base body (no build targets), built once per
/// process; the error as text (it is reported as the humanoid's).
pub fn embedded_template() -> Result<&'static BodyModel, String> {
    static TEMPLATE: std::sync::OnceLock<Result<BodyModel, String>> = std::sync::OnceLock::new();
    TEMPLATE
        .get_or_init(|| {
            let source = super::HumanSource::embedded().map_err(|e| e.to_string())?;
            let subject =
                MeshSubject::new(&source, &[], TEMPLATE_HEIGHT).map_err(|e| e.to_string())?;
            fitted_template(&subject).map_err(|e| e.to_string())
        })
        .as_ref()
        .map_err(Clone::clone)
}
