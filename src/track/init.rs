//! Automatic initialisation: where the subject stands from the silhouettes (rays through each
//! view's silhouette centroid, intersected in the least-squares sense), then a small search over
//! candidate poses (headings × the rest pose and phases of the built-in walk) scored by silhouette
//! overlap, then ICP from the best few. The same path re-initialises a lost track.

use super::evidence::ViewEvidence;
use super::icp::{Icp, IcpSettings};
use crate::body::{BodyModel, PlacedShape, Pose, ShapeKind};
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use crate::motion::clip::heading;
use crate::motion::gait::{generate, GaitParams};
use glam::{DMat3, DQuat, DVec3};

/// Headings tried, evenly spaced over the full turn.
const HEADINGS: usize = 12;
/// Phases of each gait cycle tried (besides the rest pose).
const GAIT_PHASES: usize = 6;
/// Candidates refined by ICP after the overlap search.
const REFINED: usize = 3;
/// ICP iterations per refined candidate.
const INIT_ITERATIONS: u32 = 25;
/// Elbow flexions tried on the winning candidate, radians (nearly straight, bent).
const ELBOW_TRIALS: [f64; 2] = [0.3, 1.6];
/// ICP iterations per elbow trial.
const ARM_ITERATIONS: u32 = 15;
/// Pixel step of the overlap scoring during the search.
const SEARCH_STEP: usize = 4;

/// The candidate poses of the search (root at the origin, heading zero) and scratch space.
pub struct Initialiser {
    bases: Vec<Pose>,
    /// The body centroid relative to the root for each base pose, metres.
    centroid_offsets: Vec<DVec3>,
    shapes: Vec<PlacedShape>,
    scores: Vec<(f64, usize, usize)>,
    /// Pose indices of the right and left elbow flexions (when the model has them).
    elbows: Option<[usize; 2]>,
}

/// The volume-weighted centre of `shapes`.
fn body_centroid(shapes: &[PlacedShape]) -> DVec3 {
    let (mut sum, mut weight) = (DVec3::ZERO, 0.0);
    for s in shapes {
        let (c, v) = match s.kind {
            ShapeKind::Sphere { centre, radius } => (centre, radius.powi(3) * 4.19),
            ShapeKind::Capsule { a, b, radius } => (
                (a + b) * 0.5,
                radius * radius * std::f64::consts::PI * (a - b).length(),
            ),
            ShapeKind::Box {
                centre,
                half_extents,
            } => (
                centre,
                8.0 * half_extents.x * half_extents.y * half_extents.z,
            ),
        };
        sum += c * v;
        weight += v;
    }
    if weight > 0.0 {
        sum / weight
    } else {
        DVec3::ZERO
    }
}

/// The point nearest (least squares) to the rays through each usable view's silhouette
/// centroid; `None` with fewer than two usable views or parallel rays.
pub fn triangulate_centroids(views: &[ViewEvidence]) -> Option<DVec3> {
    let mut a = DMat3::ZERO;
    let mut b = DVec3::ZERO;
    let mut n = 0;
    for v in views.iter().filter(|v| v.usable) {
        let ray = v.camera.unproject(v.centroid);
        let d = ray.direction;
        // (I − d dᵀ) projects onto the plane perpendicular to the ray.
        let p = DMat3::IDENTITY - DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        a += p;
        b += p * ray.origin;
        n += 1;
    }
    if n < 2 || a.determinant().abs() < 1e-9 {
        return None;
    }
    let x = a.inverse() * b;
    x.is_finite().then_some(x)
}

impl Initialiser {
    /// Candidate poses for `model`: the rest pose and phases of one stride of the built-in walk.
    pub fn new(model: &BodyModel) -> Self {
        let sk = &model.skeleton;
        let mut bases = vec![Pose::zero(sk)];
        // Phases of a walk. (Jog phases were tried as well: they won the overlap search on the
        // cartwheel's wide first stance facing backwards, and the arm trials below already
        // recover the jog's bent elbows.)
        let params = GaitParams {
            duration: 2.0,
            ..GaitParams::walking()
        };
        if let Ok(gait) = generate(model, &params) {
            let stride = 2.0 / params.step_frequency;
            for k in 0..GAIT_PHASES {
                let t = 0.5 + stride * k as f64 / GAIT_PHASES as f64;
                let mut p = gait.sample(sk, t);
                let h = heading(p.root_rotation());
                let q = DQuat::from_rotation_y(-h) * rotvec_to_quat(p.root_rotation());
                p.set_root_rotation(quat_to_rotvec(q));
                p.set_root_translation(DVec3::ZERO);
                bases.push(p);
            }
        }
        let mut shapes = Vec::with_capacity(model.shapes.len());
        let centroid_offsets = bases
            .iter()
            .map(|p| {
                model.place_shapes(p, &mut shapes);
                body_centroid(&shapes)
            })
            .collect();
        let elbow = |name: &str| sk.joint_index(name).map(|j| sk.joints()[j].dof_start);
        Initialiser {
            elbows: elbow("right_elbow")
                .zip(elbow("left_elbow"))
                .map(|(r, l)| [r, l]),
            scores: Vec::with_capacity(bases.len() * HEADINGS),
            bases,
            centroid_offsets,
            shapes,
        }
    }

    fn candidate(&self, base: usize, h: usize, centre: DVec3) -> Pose {
        let mut p = self.bases[base];
        let yaw = std::f64::consts::TAU * h as f64 / HEADINGS as f64;
        let turn = DQuat::from_rotation_y(yaw);
        p.set_root_rotation(quat_to_rotvec(turn * rotvec_to_quat(p.root_rotation())));
        p.set_root_translation(centre - turn * self.centroid_offsets[base]);
        p
    }

    /// Refits `pose` turned by half a turn about the vertical through its root (the other
    /// answer to the front/back ambiguity of silhouettes) with the initialisation settings.
    pub fn turned_around(
        &self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
        pose: &Pose,
    ) -> Pose {
        let mut p = *pose;
        let q = DQuat::from_rotation_y(std::f64::consts::PI) * rotvec_to_quat(p.root_rotation());
        p.set_root_rotation(quat_to_rotvec(q));
        let tracking = *icp.settings();
        icp.set_settings(IcpSettings {
            max_iterations: INIT_ITERATIONS,
            ..IcpSettings::initialisation()
        });
        icp.refine(model, views, &mut p, None);
        icp.set_settings(tracking);
        p
    }

    /// Mean silhouette overlap of `pose` over the usable views.
    pub fn overlap(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        pose: &Pose,
        step: usize,
    ) -> f64 {
        model.place_shapes(pose, &mut self.shapes);
        let (mut sum, mut n) = (0.0, 0);
        for v in views.iter().filter(|v| v.usable) {
            sum += v.overlap(&self.shapes, step);
            n += 1;
        }
        if n == 0 {
            0.0
        } else {
            sum / n as f64
        }
    }

    /// Finds a pose from the views alone: returns it with its overlap, or `None` when the
    /// subject cannot be located.
    pub fn initialise(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
    ) -> Option<(Pose, f64)> {
        let centre = triangulate_centroids(views)?;
        self.scores.clear();
        for base in 0..self.bases.len() {
            for h in 0..HEADINGS {
                let p = self.candidate(base, h, centre);
                let score = self.overlap(model, views, &p, SEARCH_STEP);
                self.scores.push((score, base, h));
            }
        }
        self.scores
            .sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap_or(std::cmp::Ordering::Equal));
        let tracking = *icp.settings();
        icp.set_settings(IcpSettings {
            max_iterations: INIT_ITERATIONS,
            ..IcpSettings::initialisation()
        });
        let mut best: Option<(Pose, f64)> = None;
        for k in 0..REFINED.min(self.scores.len()) {
            let (_, base, h) = self.scores[k];
            let mut p = self.candidate(base, h, centre);
            icp.refine(model, views, &mut p, None);
            let score = self.overlap(model, views, &p, 1);
            if best.as_ref().is_none_or(|b| score > b.1) {
                best = Some((p, score));
            }
        }
        // An arm held against the body barely changes the silhouette, and ICP does not unfold
        // it: try the winner with each elbow straight and bent.
        if let (Some((winner, _)), Some(elbows)) = (best, self.elbows) {
            icp.set_settings(IcpSettings {
                max_iterations: ARM_ITERATIONS,
                ..IcpSettings::initialisation()
            });
            for right in ELBOW_TRIALS {
                for left in ELBOW_TRIALS {
                    let mut p = winner;
                    p.values_mut()[elbows[0]] = right;
                    p.values_mut()[elbows[1]] = left;
                    icp.refine(model, views, &mut p, None);
                    let score = self.overlap(model, views, &p, 1);
                    if best.as_ref().is_none_or(|b| score > b.1) {
                        best = Some((p, score));
                    }
                }
            }
        }
        icp.set_settings(tracking);
        best
    }
}
