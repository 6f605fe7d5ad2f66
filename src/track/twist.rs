//! The forearm's twist: a bent forearm held forwards and one swung round the upper arm
//! (across the belly, or out to the side) differ only where the forearm is, a few hundred
//! pixels of a body's thousands, and on the way between them it hides in the torso's
//! silhouette, so neither the body's overlap nor ICP moves a track from the wrong one to the
//! right one. Each frame set one arm (the two in turn) is checked: the pose with that arm
//! twisted about the upper arm by each step of a full turn is scored against the current one
//! on the pixels some candidate's forearm or hand covers (the only pixels where they differ),
//! by how many of them agree with the mask; a clearly better twist is refitted by a short ICP
//! and, still better, replaces the track. Nothing allocates after start-up.

use super::evidence::{usable_views, ViewEvidence};
use super::icp::{Icp, IcpSettings};
use super::init::arm_dofs;
use crate::body::{BodyModel, PlacedShape, Pose};
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use glam::{DQuat, DVec3};

/// How many more of the compared pixels (a fraction of them, over all views) a twist must
/// explain than the current pose.
pub const TWIST_BETTER_BY: f64 = 0.03;
/// Elbow flexion from which a twist moves the forearm enough to check, radians (a straight
/// arm's twist changes nothing the views see).
pub const TWIST_MIN_BEND: f64 = 0.6;
/// ICP iterations refitting a winning twist.
pub const TWIST_REFIT_ITERATIONS: u32 = 6;
/// Twists compared: the current pose (no twist), then each further step of a full turn.
const TWISTS: usize = 12;
/// Twist steps either side of the current pose not taken as candidates: ICP turns a forearm
/// that far by itself.
const NEAR_STEPS: usize = 1;
/// A view is left out when the window round the forearms is more than 1 / this of its image.
const MAX_WINDOW_SHARE: usize = 16;
/// Most shapes a forearm and hand have.
const ARM_SHAPES: usize = 4;

/// The twist check's scratch space and counts.
pub struct TwistCheck {
    /// The placed shapes of one compared pose.
    shapes: Vec<PlacedShape>,
    /// The current pose's shapes but the checked forearm's and hand's.
    rest: Vec<PlacedShape>,
    /// Every compared pose's forearm and hand shapes, one after another, and where each
    /// pose's are in it.
    arm_shapes: Vec<PlacedShape>,
    arm_ranges: [(usize, usize); TWISTS],
    /// How many poses the current score compares.
    compared: usize,
    /// Per pixel of the view's window: bit k set where pose k's forearm or hand covers it.
    cover: Vec<u16>,
    /// The elbow's and the wrist's joint indices of each arm (their shapes are the forearm
    /// and the hand), when the skeleton has them.
    forearm_joints: [Option<[usize; 2]>; 2],
    /// The arm checked next (0: right, 1: left).
    next_side: usize,
    /// Fewest usable views for a check (0: never).
    min_views: usize,
    /// Twists adopted since start-up.
    adopted: u64,
}

impl TwistCheck {
    /// Scratch space for `model` and views of at most `max_pixels` pixels; no check with
    /// fewer than `min_views` usable views (0: none at all).
    pub fn new(model: &BodyModel, max_pixels: usize, min_views: usize) -> Self {
        let sk = &model.skeleton;
        let joints =
            |elbow: &str, wrist: &str| Some([sk.joint_index(elbow)?, sk.joint_index(wrist)?]);
        TwistCheck {
            shapes: Vec::with_capacity(model.shapes.len()),
            rest: Vec::with_capacity(model.shapes.len()),
            arm_shapes: Vec::with_capacity(TWISTS * ARM_SHAPES),
            arm_ranges: [(0, 0); TWISTS],
            compared: 0,
            cover: vec![0; max_pixels],
            forearm_joints: [
                joints("right_elbow", "right_wrist"),
                joints("left_elbow", "left_wrist"),
            ],
            next_side: 0,
            min_views,
            adopted: 0,
        }
    }

    /// Twists adopted since start-up.
    pub fn adopted(&self) -> u64 {
        self.adopted
    }

    /// Checks the next arm of `pose` on `views`: returns the better pose when a twist of it
    /// wins (refitted with `icp`), `None` when the current pose stands.
    pub fn check(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
        pose: &Pose,
    ) -> Option<Pose> {
        let usable = usable_views(views);
        if self.min_views == 0 || usable < self.min_views {
            return None;
        }
        let side = self.next_side;
        self.next_side = 1 - side;
        let sk = &model.skeleton;
        let dofs = arm_dofs(sk, side)?;
        let forearm = self.forearm_joints[side]?;
        if pose.values()[dofs.1] < TWIST_MIN_BEND {
            return None;
        }
        let mut poses = [*pose; TWISTS];
        for (k, p) in poses.iter_mut().enumerate().skip(1) {
            twist_arm(p, dofs, std::f64::consts::TAU * k as f64 / TWISTS as f64);
            p.clamp_to_limits(sk);
        }
        let scores = self.score(model, views, &poses, forearm);
        let (best, best_score) = (1 + NEAR_STEPS..TWISTS - NEAR_STEPS)
            .map(|k| (k, scores[k]))
            .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
        if best_score < scores[0] + TWIST_BETTER_BY {
            return None;
        }
        let mut candidate = poses[best];
        let tracking = *icp.settings();
        icp.set_settings(IcpSettings {
            max_iterations: TWIST_REFIT_ITERATIONS,
            ..tracking
        });
        icp.refine(model, views, &mut candidate, None);
        icp.set_settings(tracking);
        let refitted = self.score(model, views, &[*pose, candidate], forearm);
        if refitted[1] < refitted[0] + TWIST_BETTER_BY * 0.5 {
            return None;
        }
        self.adopted += 1;
        Some(candidate)
    }

    /// The fraction of the compared pixels (those some pose's forearm or hand covers, in the
    /// usable views) where each of `poses` (at most [`TWISTS`]) agrees with the mask, in
    /// their order. The poses differ only in the arm whose forearm and hand the joints
    /// `forearm` carry; the rest of the body is taken from `poses[0]`.
    fn score(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        poses: &[Pose],
        forearm: [usize; 2],
    ) -> [f64; TWISTS] {
        let poses = &poses[..poses.len().min(TWISTS)];
        self.compared = poses.len();
        self.arm_shapes.clear();
        for (k, p) in poses.iter().enumerate() {
            model.place_shapes(p, &mut self.shapes);
            let start = self.arm_shapes.len();
            let on_arm = |s: &&PlacedShape| forearm.contains(&s.joint);
            self.arm_shapes
                .extend(self.shapes.iter().filter(on_arm).take(ARM_SHAPES).copied());
            self.arm_ranges[k] = (start, self.arm_shapes.len());
            if k == 0 {
                self.rest.clear();
                self.rest
                    .extend(self.shapes.iter().filter(|s| !on_arm(s)).copied());
            }
        }
        let mut agree = [0u32; TWISTS];
        let mut total = 0u32;
        for v in views.iter().filter(|v| v.usable) {
            total += self.score_view(v, &mut agree);
        }
        let mut scores = [0.0; TWISTS];
        if total > 0 {
            for (s, a) in scores.iter_mut().zip(agree) {
                *s = a as f64 / total as f64;
            }
        }
        scores
    }

    /// Adds each pose's agreeing pixels in view `v` to `agree`; returns the pixels compared.
    fn score_view(&mut self, v: &ViewEvidence, agree: &mut [u32; TWISTS]) -> u32 {
        let (w, h) = (v.width(), v.height());
        let raster = v.raster();
        // The window round every pose's forearm and hand.
        let mut window = (w, h, 0, 0);
        let mut rects = [(0, 0, 0, 0); TWISTS];
        let ranges = &self.arm_ranges[..self.compared];
        for (k, &(a, b)) in ranges.iter().enumerate() {
            let r = raster.prepare(&self.arm_shapes[a..b]).union;
            rects[k] = r;
            if r.2 > r.0 && r.3 > r.1 {
                window = (
                    window.0.min(r.0),
                    window.1.min(r.1),
                    window.2.max(r.2),
                    window.3.max(r.3),
                );
            }
        }
        let (x0, y0, x1, y1) = window;
        if x1 <= x0 || y1 <= y0 {
            return 0;
        }
        let ww = x1 - x0;
        let area = ww * (y1 - y0);
        // A forearm that fills a good part of the image is at the lens: the view is left out,
        // which bounds the work.
        if area > self.cover.len() || area * MAX_WINDOW_SHARE > w * h {
            return 0;
        }
        let cover = &mut self.cover[..area];
        cover.fill(0);
        for (k, &(a, b)) in self.arm_ranges[..self.compared].iter().enumerate() {
            let p = raster.prepare(&self.arm_shapes[a..b]);
            let (rx0, ry0, rx1, ry1) = rects[k];
            for y in ry0..ry1 {
                for x in rx0..rx1 {
                    if raster.covers(&p, y * w + x) {
                        cover[(y - y0) * ww + (x - x0)] |= 1 << k;
                    }
                }
            }
        }
        let rest = raster.prepare(&self.rest);
        let mut compared = 0;
        for y in y0..y1 {
            for x in x0..x1 {
                let bits = cover[(y - y0) * ww + (x - x0)];
                if bits == 0 {
                    continue;
                }
                let i = y * w + x;
                let observed = v.mask[i] != 0;
                let body = raster.covers(&rest, i);
                for (k, a) in agree[..self.compared].iter_mut().enumerate() {
                    let model = body || bits & (1 << k) != 0;
                    *a += u32::from(model == observed);
                }
                compared += 1;
            }
        }
        compared
    }
}

/// Twists the arm of `pose` whose DoF starts are `(shoulder, elbow)` by `angle`
/// radians about the upper arm's own axis (the shoulder's local −y), the upper arm staying
/// where it is and the bent forearm swinging round it. Not clamped to the limits.
fn twist_arm(pose: &mut Pose, (shoulder, _): (usize, usize), angle: f64) {
    let v = pose.values_mut();
    let r = DVec3::new(v[shoulder], v[shoulder + 1], v[shoulder + 2]);
    let q = rotvec_to_quat(r) * DQuat::from_rotation_y(angle);
    let t = quat_to_rotvec(q);
    v[shoulder..shoulder + 3].copy_from_slice(&[t.x, t.y, t.z]);
}
