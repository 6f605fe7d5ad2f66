//! Self-penetration: a limb may touch the body but not pass into it. Silhouettes say nothing
//! about an arm held inside the torso's outline (in every view it adds no pixel and takes
//! none away), so ICP lets a lost arm sink into the chest and stay there, and a leg cross
//! through the other leg. A one-sided term keeps them apart: for each watched pair of body
//! shapes (an arm's shapes against the pelvis and torso, each leg's against the other's), the
//! distance between the shapes' axes must not fall below the sum of their radii less a
//! tolerance; below it, a residual (the shortfall, in pixel-equivalents) enters the ICP's
//! normal equations with the derivatives of that distance by every DoF of both chains.
//!
//! The tolerance is [`TOLERANCE_M`] plus how far the pair already overlaps at the skeleton's
//! zero pose (the arms hang beside the torso there): the shapes are approximations of a
//! skin, and the term is for limbs that have gone wrong, not for contact. Where a limb shape
//! hangs from the joint that carries the other shape (the upper arm from the chest, the two
//! thighs from the pelvis), only its distal half is tested: the two always meet at the joint.
//!
//! Work per linearisation: at most [`MAX_PAIRS`] segment–segment distances. Nothing
//! allocates after construction.

use crate::body::{BodyModel, BodyPart, PlacedShape, ShapeKind, MAX_DOF, MAX_JOINTS};
use glam::DVec3;

/// Overlap of two shapes tolerated beyond their overlap at the zero pose, metres. A jogger's
/// forearm swings just in front of the chest, and the torso's two capsules are a crude
/// rounded box: with 1 cm, the term pushed such forearms away (sim-8cam jog seeds 3, 4 and 6
/// went from 21 to 29 mm); a limb lost inside the body is deeper than 3 cm.
pub const TOLERANCE_M: f64 = 0.03;
/// Pixel-equivalents of one metre of penetration (1 cm costs as a 10 px contour residual).
pub const PX_PER_M: f64 = 1000.0;
/// Weight of one pair's residual, in contour correspondences.
pub const WEIGHT: f64 = 4.0;
/// Most shape pairs watched.
pub const MAX_PAIRS: usize = 32;

/// One end of a pair: a shape index, and the part of its axis tested (from `from` of the way
/// between its proximal and distal ends to the distal end).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Member {
    shape: usize,
    /// True when the shape's `b` is its proximal end (nearer its joint).
    b_proximal: bool,
    from: f64,
}

/// One watched pair and the axis distance it must keep, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pair {
    first: Member,
    second: Member,
    min_distance: f64,
}

/// The pairs of a body model's shapes that must not pass into each other. The distances are
/// the start-up model's, not refreshed by actor calibration: it moves radii by up to about
/// 2 cm (the pelvis 114 → 93 mm, the torso 103 → 111 mm in a jog), which the 3 cm
/// [`TOLERANCE_M`] absorbs.
#[derive(Debug, Clone)]
pub struct SelfCollision {
    pairs: Vec<Pair>,
    /// The DoF the term may move: those of joints carrying a limb's shapes. The trunk is left
    /// to the images (an arm against the pelvis must not bend the chest away).
    limb_dof: [bool; MAX_DOF],
}

/// The side of a joint by its name (`right_…`, `left_…`), if it has one.
fn side(name: &str) -> Option<bool> {
    if name.starts_with("right_") {
        Some(true)
    } else if name.starts_with("left_") {
        Some(false)
    } else {
        None
    }
}

/// The axis segment and radius of a placed shape (a sphere is a point); `None` for a box.
fn axis(shape: &PlacedShape) -> Option<(DVec3, DVec3, f64)> {
    match shape.kind {
        ShapeKind::Capsule { a, b, radius } => Some((a, b, radius)),
        ShapeKind::Sphere { centre, radius } => Some((centre, centre, radius)),
        ShapeKind::Box { .. } => None,
    }
}

/// The tested part of `m`'s axis in `shapes`, proximal end first, and its radius.
fn segment(shapes: &[PlacedShape], m: &Member) -> Option<(DVec3, DVec3, f64)> {
    let (a, b, r) = axis(shapes.get(m.shape)?)?;
    let (p, d) = if m.b_proximal { (b, a) } else { (a, b) };
    Some((p + (d - p) * m.from, d, r))
}

/// The closest points of segments p0–p1 and q0–q1 (Ericson, Real-Time Collision Detection
/// 5.1.9).
fn closest_points(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> (DVec3, DVec3) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    const EPS: f64 = 1e-12;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > EPS {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (p0 + d1 * s, q0 + d2 * t)
}

/// How far the axes of a pair are apart at `shapes`, with the closest points.
fn distance(shapes: &[PlacedShape], pair: &Pair) -> Option<(f64, DVec3, DVec3)> {
    let (p0, p1, _) = segment(shapes, &pair.first)?;
    let (q0, q1, _) = segment(shapes, &pair.second)?;
    let (p, q) = closest_points(p0, p1, q0, q1);
    Some(((p - q).length(), p, q))
}

impl SelfCollision {
    /// The pairs of `model`: each arm's upper arm, forearm and hand against the pelvis and
    /// torso, each leg's thigh and shank against the other leg's; their distances measured
    /// at the skeleton's zero pose.
    pub fn new(model: &BodyModel) -> Self {
        let sk = &model.skeleton;
        let joints = sk.joints();
        let member = |shape: usize, halved: bool| {
            let s = &model.shapes[shape];
            let b_proximal = match s.kind {
                ShapeKind::Capsule { a, b, .. } => b.length() < a.length(),
                _ => false,
            };
            Member {
                shape,
                b_proximal,
                from: if halved { 0.5 } else { 0.0 },
            }
        };
        let is_box = |k: usize| matches!(model.shapes[k].kind, ShapeKind::Box { .. });
        let parent_of = |k: usize| joints[model.shapes[k].joint].parent;
        let arm =
            |p: BodyPart| matches!(p, BodyPart::UpperArm | BodyPart::Forearm | BodyPart::Hand);
        let trunk = |p: BodyPart| matches!(p, BodyPart::Pelvis | BodyPart::Torso);
        let leg = |p: BodyPart| matches!(p, BodyPart::Thigh | BodyPart::Shank);
        let mut candidates = Vec::new();
        for (i, si) in model.shapes.iter().enumerate() {
            for (k, other) in model.shapes.iter().enumerate().skip(i + 1) {
                if is_box(i) || is_box(k) {
                    continue;
                }
                let (pi, pk) = (si.part, other.part);
                let (ni, nk) = (&joints[si.joint].name, &joints[other.joint].name);
                let arm_trunk = (arm(pi) && trunk(pk)) || (arm(pk) && trunk(pi));
                let legs =
                    leg(pi) && leg(pk) && side(ni).zip(side(nk)).is_some_and(|(a, b)| a != b);
                if !(arm_trunk || legs) {
                    continue;
                }
                // A limb shape hanging from the other shape's joint, or two hanging from one
                // joint: only the distal halves.
                let (ji, jk) = (si.joint, other.joint);
                let hangs_i = parent_of(i) == Some(jk) || parent_of(i) == parent_of(k);
                let hangs_k = parent_of(k) == Some(ji) || parent_of(i) == parent_of(k);
                let (first, second) = (
                    member(i, hangs_i && !trunk(pi)),
                    member(k, hangs_k && !trunk(pk)),
                );
                candidates.push(Pair {
                    first,
                    second,
                    min_distance: 0.0,
                });
            }
        }
        candidates.truncate(MAX_PAIRS);
        // The zero pose's overlap is allowed (and the tolerance beyond it).
        let mut placed = Vec::with_capacity(model.shapes.len());
        model.place_shapes(&crate::body::Pose::zero(sk), &mut placed);
        for pair in candidates.iter_mut() {
            let radii = segment(&placed, &pair.first).map_or(0.0, |s| s.2)
                + segment(&placed, &pair.second).map_or(0.0, |s| s.2);
            let at_zero = distance(&placed, pair).map_or(radii, |d| d.0);
            let overlap_at_zero = (radii - at_zero).max(0.0);
            pair.min_distance = (radii - overlap_at_zero - TOLERANCE_M).max(0.0);
        }
        let mut limb_dof = [false; MAX_DOF];
        for shape in &model.shapes {
            let limb = matches!(
                shape.part,
                BodyPart::UpperArm
                    | BodyPart::Forearm
                    | BodyPart::Hand
                    | BodyPart::Thigh
                    | BodyPart::Shank
                    | BodyPart::Foot
            );
            let joint = &joints[shape.joint];
            if limb {
                let n = joint.kind.dof_count();
                for d in limb_dof.iter_mut().skip(joint.dof_start).take(n) {
                    *d = true;
                }
            }
        }
        SelfCollision {
            pairs: candidates,
            limb_dof,
        }
    }

    /// Pairs watched.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True when no pair is watched (a skeleton without the humanoid's limbs).
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The deepest penetration beyond a pair's allowance at `shapes` (placed at some pose),
    /// metres; 0 when every pair keeps its distance.
    pub fn worst_penetration(&self, shapes: &[PlacedShape]) -> f64 {
        self.pairs
            .iter()
            .filter_map(|p| distance(shapes, p).map(|d| p.min_distance - d.0))
            .fold(0.0, f64::max)
    }

    /// Calls `row` with each violated pair's residual (the shortfall of its distance, metres,
    /// negative) and, per DoF, the derivative of its distance (the closest points' world
    /// velocities per unit of the DoF, from `velocity(dof, point)`, along the line between
    /// them), for the limbs' DoF only. `columns[j][..column_counts[j]]` are the DoF moving joint `j`.
    pub(crate) fn violations(
        &self,
        shapes: &[PlacedShape],
        columns: &[[usize; MAX_DOF]; MAX_JOINTS],
        column_counts: &[usize; MAX_JOINTS],
        velocity: impl Fn(usize, DVec3) -> DVec3,
        mut row: impl FnMut(f64, &[f64; MAX_DOF]),
    ) {
        for pair in &self.pairs {
            let Some((d, p, q)) = distance(shapes, pair) else {
                continue;
            };
            let shortfall = d - pair.min_distance;
            if shortfall >= 0.0 || d < 1e-6 {
                continue;
            }
            let n = (p - q) / d;
            let mut grad = [0.0f64; MAX_DOF];
            for (m, point, sign) in [(&pair.first, p, 1.0), (&pair.second, q, -1.0)] {
                let j = shapes[m.shape].joint;
                for &c in &columns[j][..column_counts[j]] {
                    if self.limb_dof[c] {
                        grad[c] += sign * n.dot(velocity(c, point));
                    }
                }
            }
            row(shortfall, &grad);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{nominal_humanoid, Pose};

    fn placed(model: &BodyModel, pose: &Pose) -> Vec<PlacedShape> {
        let mut shapes = Vec::new();
        model.place_shapes(pose, &mut shapes);
        shapes
    }

    #[test]
    fn closest_points_of_crossing_and_parallel_segments() {
        let (p, q) = closest_points(
            DVec3::new(-1.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.5, 1.0, -1.0),
            DVec3::new(0.5, 1.0, 1.0),
        );
        assert!((p - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-12, "{p}");
        assert!((q - DVec3::new(0.5, 1.0, 0.0)).length() < 1e-12, "{q}");
        let (p, q) = closest_points(
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(3.0, 2.0, 0.0),
            DVec3::new(4.0, 2.0, 0.0),
        );
        assert!(
            (p - DVec3::X).length() < 1e-12 && (q - DVec3::new(3.0, 2.0, 0.0)).length() < 1e-12
        );
        // A point (a sphere's centre) against a segment.
        let (p, q) = closest_points(DVec3::Y, DVec3::Y, DVec3::ZERO, DVec3::X * 2.0);
        assert!((p - DVec3::Y).length() < 1e-12 && q.length() < 1e-12);
    }

    #[test]
    fn the_zero_pose_is_allowed_and_an_arm_in_the_chest_is_not() {
        let model = nominal_humanoid().unwrap();
        let c = SelfCollision::new(&model);
        assert!(
            c.len() >= 10,
            "arms against the trunk, legs against legs: {}",
            c.len()
        );
        let sk = &model.skeleton;
        let zero = Pose::zero(sk);
        assert_eq!(c.worst_penetration(&placed(&model, &zero)), 0.0);
        // The right arm swung across the chest (about the forward axis, into the body), the
        // elbow bent so the forearm lies inside the torso.
        let mut inside = zero;
        let s = sk.dof_start_of("right_shoulder").unwrap();
        inside.values_mut()[s] = 1.2;
        let e = sk.dof_start_of("right_elbow").unwrap();
        inside.values_mut()[e] = 1.5;
        let depth = c.worst_penetration(&placed(&model, &inside));
        assert!(depth > 0.03, "{depth}");
        // Arms out to the side: clear.
        let mut out = zero;
        out.values_mut()[s] = -1.5;
        let l = sk.dof_start_of("left_shoulder").unwrap();
        out.values_mut()[l] = 1.5;
        assert_eq!(c.worst_penetration(&placed(&model, &out)), 0.0);
    }

    #[test]
    fn the_distance_derivatives_match_finite_differences() {
        use crate::body::JointKind;
        use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
        let model = nominal_humanoid().unwrap();
        let sk = &model.skeleton;
        let c = SelfCollision::new(&model);
        let dof = |name: &str| sk.dof_start_of(name).unwrap();
        let mut pose = Pose::zero(sk);
        pose.values_mut()[dof("right_shoulder")] = 1.0;
        pose.values_mut()[dof("right_shoulder") + 2] = 0.4;
        pose.values_mut()[dof("right_elbow")] = 1.2;
        // The chain columns and DoF twists, as the ICP builds them.
        let mut columns = [[0usize; MAX_DOF]; MAX_JOINTS];
        let mut counts = [0usize; MAX_JOINTS];
        let mut chain = [0usize; MAX_JOINTS];
        for j in 0..sk.joints().len() {
            let n = sk.chain(j, &mut chain);
            for &k in &chain[..n] {
                let joint = &sk.joints()[k];
                for d in 0..joint.kind.dof_count() {
                    columns[j][counts[j]] = joint.dof_start + d;
                    counts[j] += 1;
                }
            }
        }
        let mut transforms = [glam::DAffine3::IDENTITY; MAX_JOINTS];
        crate::body::kinematics::forward_kinematics(sk, &pose, &mut transforms);
        let mut twist = [(DVec3::ZERO, DVec3::ZERO); MAX_DOF];
        for (j, joint) in sk.joints().iter().enumerate() {
            let t = &transforms[j];
            match joint.kind {
                JointKind::Ball => {
                    for a in 0..3 {
                        let w = t.matrix3 * DVec3::AXES[a];
                        twist[joint.dof_start + a] = (w, -w.cross(t.translation));
                    }
                }
                JointKind::Hinge { axis } => {
                    let w = t.matrix3 * axis;
                    twist[joint.dof_start] = (w, -w.cross(t.translation));
                }
                _ => {}
            }
        }
        let shapes = placed(&model, &pose);
        let mut rows = Vec::new();
        c.violations(
            &shapes,
            &columns,
            &counts,
            |d, x| twist[d].0.cross(x) + twist[d].1,
            |shortfall, grad| rows.push((shortfall, *grad)),
        );
        assert!(!rows.is_empty(), "the bent arm is inside the chest");
        // The deepest violation's shortfall against finite differences of the pose, each
        // DoF moved as the ICP moves it (a ball joint by a local rotation).
        let deepest = |p: &Pose| {
            let shapes = placed(&model, p);
            let mut worst = f64::INFINITY;
            c.violations(
                &shapes,
                &columns,
                &counts,
                |_, _| DVec3::ZERO,
                |s, _| worst = worst.min(s),
            );
            worst
        };
        let (s0, grad) = rows
            .iter()
            .copied()
            .fold((f64::INFINITY, [0.0; MAX_DOF]), |a, r| {
                if r.0 < a.0 {
                    r
                } else {
                    a
                }
            });
        assert!((deepest(&pose) - s0).abs() < 1e-12);
        let h = 1e-6;
        for name in ["right_shoulder", "right_elbow"] {
            let joint = &sk.joints()[sk.joint_index(name).unwrap()];
            for a in 0..joint.kind.dof_count() {
                let mut p = pose;
                let s = joint.dof_start;
                if joint.kind == JointKind::Ball {
                    let r = DVec3::from_slice(&p.values()[s..s + 3]);
                    let r = quat_to_rotvec(rotvec_to_quat(r) * rotvec_to_quat(DVec3::AXES[a] * h));
                    p.values_mut()[s..s + 3].copy_from_slice(&r.to_array());
                } else {
                    p.values_mut()[s] += h;
                }
                let numeric = (deepest(&p) - s0) / h;
                assert!(
                    (numeric - grad[s + a]).abs() < 1e-4,
                    "{name} {a}: numeric {numeric}, analytic {}",
                    grad[s + a]
                );
            }
        }
        // The trunk is left alone.
        assert_eq!(grad[dof("chest")], 0.0);
    }
}
