//! The per-frame-set tracker: plans each frame set (the prediction, and from it the
//! segmentation stage's [`SegmentRequest`]: windows around the predicted subject and the shape
//! prior), then takes the segmented views and either initialises (first frame set or after
//! losing the track), tracks with bounded ICP from the prediction, or — with fewer usable views
//! than `tracker.min_views` — reports the prediction itself, flagged PREDICTED.

use super::calibrate::ActorCalibration;
use super::evidence::{usable_views, ViewEvidence};
use super::icp::{Icp, IcpReport, IcpSettings, PriorTerm};
use super::init::{faces_against, InitStep, Initialiser};
use super::recovery::{Fit, Recovery, Verdict};
use super::residual::ResidualWatch;
use super::twist::TwistCheck;
use crate::body::{humanoid, BodyModel, JointKind, PlacedShape, Pose, Skeleton};
use crate::clock::SharedClock;
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use crate::prior::MotionPrior;
use crate::segment::stage::{SegmentRequest, SegmentedView};
use crate::Error;
use firmware_host::PoseStatus;
use glam::{DQuat, DVec3};
use rig_config::Rig;

/// Mean silhouette overlap (IoU) below which a fitted pose is suspect.
pub const SUSPECT_OVERLAP: f64 = 0.45;
/// Consecutive suspect frame sets after which the track counts as lost (and re-initialises).
pub const LOST_AFTER: u32 = 3;
/// Margin of the segmentation window around the predicted silhouette's box, pixels (plus a
/// twentieth of the box): the subject moves a few pixels per frame set.
const REGION_MARGIN_PX: usize = 12;

/// Pixel step of the per-frame overlap check.
const CHECK_STEP: usize = 8;
/// Fraction of the last frame-to-frame change carried into the prediction: less than one, as
/// the velocity of noisy estimates overshoots.
const VELOCITY_GAIN: f64 = 0.7;
/// The same for the knees' flexion: all of it. The silhouettes constrain a knee least of all
/// (an 8.6° error moves the shin's outline 1.4–2.3 px in the default rigs' views), so a frame
/// set's fit moves it only about 15 % of the way from the prediction towards the truth, and a
/// knee predicted with less than its whole velocity lags the motion (BENCHMARKS.md, session 19).
const KNEE_VELOCITY_GAIN: f64 = 1.0;
/// The same for the root's translation, when the last fit had at least
/// [`FULL_VELOCITY_MIN_VIEWS`] views: all of it. The torso's outlines pin where the body is, so
/// its velocity is not the noisy kind, and 0.7 of it left a runner's fit behind: a few
/// iterations spend themselves catching up (sim-4cam run MPJPE median 22.8 → 20.3 mm, and
/// better in 89 of the suite's 93 runs; 1.2 a little better still, but past the velocity:
/// BENCHMARKS.md, session 26). The root's rotation stays at 0.7 (1.0 lost two cartwheels).
const ROOT_TRANSLATION_VELOCITY_GAIN: f64 = 1.0;
/// Fewest views of the last fit for [`ROOT_TRANSLATION_VELOCITY_GAIN`]; with fewer the root's
/// translation is predicted with [`VELOCITY_GAIN`] like the rest. Two views pin the depth
/// weakly: a fit closes only part of the prediction's error along it, and with all of the
/// velocity carried on the error grows from set to set (the vivid loopback's 2-camera run, a
/// subject standing still between dropped frames: the root swung ±15 cm and a knee folded).
const FULL_VELOCITY_MIN_VIEWS: usize = 3;

/// What the tracker made of one frame set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackOutput {
    /// The pose (always finite).
    pub pose: Pose,
    /// How it was obtained.
    pub status: PoseStatus,
    /// Views whose silhouette was used.
    pub views_used: usize,
    /// ICP iterations spent.
    pub iterations: u32,
    /// RMS residual of the fit, pixels (0 when not fitted).
    pub rms_px: f64,
    /// Mean silhouette overlap of the pose with the views (0 when not fitted).
    pub overlap: f64,
    /// True when this frame set (re-)initialised the track.
    pub initialised: bool,
    /// Time spent segmenting the views, milliseconds.
    pub segment_ms: f64,
    /// True when the time budget ([`Tracker::set_budget`]) cut ICP short (the pose is then
    /// DEGRADED).
    pub budget_cut: bool,
}

/// `last` moved on by `gain` times the change from `prev` to `last`, clamped to the limits;
/// `last` itself if the result is not finite.
pub fn extrapolate(skeleton: &Skeleton, prev: &Pose, last: &Pose, gain: f64) -> Pose {
    let mut p = *last;
    let (a, b) = (last.values(), prev.values());
    let quat = |v: &[f64], s: usize| rotvec_to_quat(DVec3::from_slice(&v[s..s + 3]));
    let scaled = |q: DQuat| quat_to_rotvec(q) * gain;
    for joint in skeleton.joints() {
        let s = joint.dof_start;
        match joint.kind {
            JointKind::Root => {
                for k in 0..3 {
                    p.values_mut()[s + k] = a[s + k] + gain * (a[s + k] - b[s + k]);
                }
                let (qa, qb) = (quat(a, s + 3), quat(b, s + 3));
                let step = rotvec_to_quat(scaled(qa * qb.inverse()));
                let r = quat_to_rotvec(step * qa);
                p.values_mut()[s + 3..s + 6].copy_from_slice(&r.to_array());
            }
            JointKind::Ball => {
                let (qa, qb) = (quat(a, s), quat(b, s));
                let step = rotvec_to_quat(scaled(qb.inverse() * qa));
                let r = quat_to_rotvec(qa * step);
                p.values_mut()[s..s + 3].copy_from_slice(&r.to_array());
            }
            JointKind::Hinge { .. } => p.values_mut()[s] = a[s] + gain * (a[s] - b[s]),
            JointKind::Fixed => {}
        }
    }
    p.clamp_to_limits(skeleton);
    if p.is_finite() {
        p
    } else {
        *last
    }
}

/// Each view's evidence takes its segmented view (`segmented[i]` for `views[i]`; missing: no
/// frame) and prepares its boundary and samples; the views are independent, so halved
/// recursively across the thread pool when `parallel` (rayon's join: no thread is spawned and
/// nothing allocates inside the pipeline's pool).
fn accept_views(
    views: &mut [ViewEvidence],
    segmented: &[SegmentedView],
    min_area: usize,
    parallel: bool,
) {
    if !parallel || views.len() <= 1 {
        for (i, view) in views.iter_mut().enumerate() {
            match segmented.get(i) {
                Some(v) => view.accept(v, min_area),
                None => {
                    view.clear();
                    view.prepare(min_area);
                }
            }
        }
        return;
    }
    let mid = views.len() / 2;
    let (va, vb) = views.split_at_mut(mid);
    let (sa, sb) = segmented.split_at(mid.min(segmented.len()));
    rayon::join(
        || accept_views(va, sa, min_area, parallel),
        || accept_views(vb, sb, min_area, parallel),
    );
}

/// Frame sets over which the walking direction is compared with the heading.
const HEADING_WINDOW: usize = 20;
/// The check runs only in this many frame sets after an initialisation in which the subject
/// moves (a root step of [`HEADING_STILL_STEP_M`] or more): a subject who stands still after
/// it, or a recording's frame seen again and again (the vivid loopback holds its first frame
/// of the subject for 4 s), is checked once it walks.
const HEADING_CHECK_FRAMES: u32 = 90;
/// Root step between frame sets below which the subject counts as standing still, metres (a
/// walk steps about 25 mm a set at 60 fps; a fit of the same frame again moves well under 1).
const HEADING_STILL_STEP_M: f64 = 0.005;
/// Least root travel over the window for the check, metres (a walk covers about 0.4 m in the
/// window; the vivid loopback's 2-camera recording 0.13 m over the initialisation's
/// provisional poses, 0.34 m in the 16 frame sets it tracks).
const HEADING_MIN_TRAVEL: f64 = 0.12;

/// What [`Tracker::request`] planned for the next frame set.
#[derive(Debug, Clone, Copy)]
struct Plan {
    /// When the frame set's work began on the tracker's clock, microseconds (its time budget
    /// counts from here).
    started_us: u64,
    /// The pose ICP starts from.
    prediction: Option<Pose>,
    /// The pose reported when too few views are usable.
    drop_prediction: Option<Pose>,
    /// The motion prior's pull, when it matches the recent track closely.
    prior: Option<PriorTerm>,
}

/// Tracker state and buffers, sized for one rig at start-up.
pub struct Tracker {
    model: BodyModel,
    /// The pose columns of the knees' flexion (predicted with [`KNEE_VELOCITY_GAIN`]).
    knee_dofs: [Option<usize>; 2],
    /// Usable views of the last frame set that was fitted (not predicted).
    fitted_views: usize,
    /// Estimates the subject's dimensions from the first seconds of tracking.
    calibration: ActorCalibration,
    views: Vec<ViewEvidence>,
    icp: Icp,
    init: Initialiser,
    min_views: usize,
    min_area: usize,
    refine_masks: bool,
    /// Prepare the views' evidence on the pool's two threads (the machine has the cores).
    parallel: bool,
    /// What the next frame set's segmentation is asked for.
    request: SegmentRequest,
    /// The next frame set's plan, once [`request`](Self::request) made it.
    plan: Option<Plan>,
    /// The motion-database prior, when there is one.
    prior: Option<MotionPrior>,
    /// The last frame set's status, pose and whether it initialised, not yet fed to the prior.
    pending_prior: Option<(PoseStatus, Pose, bool)>,
    /// The caller settles the prior itself (after sending the pose).
    defer_prior: bool,
    /// Time for one frame set from its plan ([`request`](Self::request)); `None`: no limit.
    budget: Option<std::time::Duration>,
    /// Where the budget's time comes from.
    clock: SharedClock,
    last: Option<Pose>,
    previous: Option<Pose>,
    suspect: u32,
    /// The track's average ICP residual: a pose that fits its images badly for a while is
    /// reported DEGRADED, not TRACKED.
    residual: ResidualWatch,
    /// Re-searches a fit that stays poor.
    recovery: Recovery,
    /// The forearms' twist check.
    twist: TwistCheck,
    /// Spread the initialisation over frame sets (a bounded share each) rather than finish it
    /// in one.
    spread_initialisation: bool,
    shapes: Vec<PlacedShape>,
    /// Root positions of the last frame sets (a ring), for the heading check.
    recent_roots: [DVec3; HEADING_WINDOW],
    recent_count: usize,
    /// The first root put there since the initialisation began (the heading check's
    /// reference for a subject who covers the distance slowly).
    first_root: DVec3,
    /// Frame sets since the last initialisation in which the subject moved.
    since_init: u32,
    heading_checked: bool,
}

impl Tracker {
    /// A tracker for `rig`'s cameras and subject.
    pub fn new(rig: &Rig) -> Result<Self, Error> {
        let model = humanoid(&rig.subject)?;
        let views: Vec<ViewEvidence> = (0..rig.cameras.len())
            .map(|i| ViewEvidence::new(rig, i))
            .collect();
        let (w, h) = views
            .iter()
            .fold((0, 0), |(w, h), v| (w.max(v.width()), h.max(v.height())));
        let icp = Icp::new(
            &model,
            views.len(),
            w,
            h,
            IcpSettings {
                interior_weight: rig.tracker.edge_weight,
                ..IcpSettings::tracking(rig.tracker.max_iterations)
            },
        );
        Ok(Tracker {
            init: Initialiser::new(&model),
            twist: TwistCheck::new(
                &model,
                rig.cameras
                    .iter()
                    .map(|c| c.width as usize * c.height as usize)
                    .max()
                    .unwrap_or(0),
                rig.tracker.twist_min_views,
            ),
            calibration: ActorCalibration::new(&model, &rig.subject, rig.cameras.len()),
            shapes: Vec::with_capacity(model.shapes.len()),
            min_views: rig.tracker.min_views.max(1),
            min_area: rig.segmentation.min_blob_area as usize,
            refine_masks: false,
            parallel: std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2),
            request: SegmentRequest::default(),
            plan: None,
            prior: None,
            pending_prior: None,
            defer_prior: false,
            budget: None,
            clock: crate::clock::system_clock(),
            knee_dofs: ["right_knee", "left_knee"].map(|name| model.skeleton.dof_start_of(name)),
            fitted_views: 0,
            model,
            views,
            icp,
            last: None,
            previous: None,
            suspect: 0,
            residual: ResidualWatch::new(rig.tracker.suspect_residual_px),
            recovery: Recovery::new(),
            spread_initialisation: true,
            recent_roots: [DVec3::ZERO; HEADING_WINDOW],
            recent_count: 0,
            first_root: DVec3::ZERO,
            since_init: 0,
            heading_checked: false,
        })
    }

    /// Turns the level-set refinement of each mask (pulled towards the predicted pose) on or off.
    pub fn set_refine_masks(&mut self, on: bool) {
        self.refine_masks = on;
    }

    /// Uses the motion-database prior `prior` (or none: the constant-velocity prediction).
    pub fn set_prior(&mut self, prior: Option<MotionPrior>) {
        self.prior = prior;
    }

    /// The motion prior in use.
    pub fn prior(&self) -> Option<&MotionPrior> {
        self.prior.as_ref()
    }

    /// Replaces the tracked state by `pose` (an operator's correction, or a test forcing a
    /// wrong track): the next frame set starts from it.
    pub fn reset_to(&mut self, pose: Pose) {
        self.last = Some(pose);
        self.previous = None;
        self.suspect = 0;
    }

    /// The tracker's body model (its dimensions as actor calibration has estimated them).
    pub fn model(&self) -> &BodyModel {
        &self.model
    }

    /// The recovery search: searches started and candidates adopted since start-up.
    pub fn recovery_counts(&self) -> (u64, u64) {
        self.recovery.counts()
    }

    /// Forearm twists adopted since start-up (see [`super::twist`]).
    pub fn twists_adopted(&self) -> u64 {
        self.twist.adopted()
    }

    /// The actor calibration: its state and estimates.
    pub fn calibration(&self) -> &ActorCalibration {
        &self.calibration
    }

    /// The per-view evidence of the last frame set.
    pub fn views(&self) -> &[ViewEvidence] {
        &self.views
    }

    /// The fewest usable views for a fitted pose (the rig's `tracker.min_views`).
    pub fn min_views(&self) -> usize {
        self.min_views
    }

    /// The constant-velocity prediction from the last two poses (the last pose alone when
    /// there is only one), 0.7 (`VELOCITY_GAIN`) of the last change carried on
    /// (all of the knees', all of the root translation's after a fit on 3
    /// views or more: `ROOT_TRANSLATION_VELOCITY_GAIN`, `FULL_VELOCITY_MIN_VIEWS`). Rotations are
    /// extrapolated as rotations (the root's in the world frame, ball joints' in their own), so
    /// a rotation vector wrapping through π does not send the prediction spinning.
    pub fn predict(&self) -> Option<Pose> {
        let last = self.last?;
        let Some(prev) = self.previous else {
            return Some(last);
        };
        let sk = &self.model.skeleton;
        let mut p = extrapolate(sk, &prev, &last, VELOCITY_GAIN);
        for k in self.knee_dofs.into_iter().flatten() {
            let (a, b) = (last.values()[k], prev.values()[k]);
            p.values_mut()[k] = a + KNEE_VELOCITY_GAIN * (a - b);
        }
        if self.fitted_views >= FULL_VELOCITY_MIN_VIEWS {
            let (a, b) = (last.root_translation(), prev.root_translation());
            p.set_root_translation(a + ROOT_TRANSLATION_VELOCITY_GAIN * (a - b));
        }
        p.clamp_to_limits(sk);
        Some(if p.is_finite() { p } else { last })
    }

    /// Plans the next frame set (settling the last one's prior first) and returns what its
    /// segmentation needs: per camera the window around the predicted subject, and the shape
    /// prior when the masks are refined. Calling it again before [`track`](Self::track)
    /// returns the same plan.
    pub fn request(&mut self) -> &SegmentRequest {
        if self.plan.is_none() {
            self.plan = Some(self.plan_next());
        }
        &self.request
    }

    fn plan_next(&mut self) -> Plan {
        let started_us = self.clock.now_us();
        // A caller that deferred the last update and did not settle it: settle it now.
        self.settle();
        // The motion prior's prediction when it has matched the recent track, else constant
        // velocity. While tracking, only a close match is trusted (a poor one predicts worse
        // than the velocity); through a drop any match beats extrapolating the velocity.
        let database_prediction = match (&self.prior, &self.last) {
            (Some(mp), Some(last)) => mp.predict(&self.model, last),
            _ => None,
        };
        let prior = match (&self.prior, database_prediction) {
            (Some(mp), Some(pose)) if mp.is_close() => Some(PriorTerm {
                pose,
                weight: mp.weight,
            }),
            _ => None,
        };
        let prediction = prior.map(|p| p.pose).or_else(|| self.predict());
        let drop_prediction = match (&self.prior, &self.last) {
            (Some(mp), Some(last)) => {
                mp.predict_through_drop(&self.model, last, database_prediction)
            }
            _ => None,
        }
        .or(prediction);
        // The model at the prediction: it places the segmentation windows and, when refining,
        // the level set's shape prior.
        let tracking = self.last.is_some();
        let placed = match &prediction {
            Some(p) if tracking || self.refine_masks => {
                self.model.place_shapes(p, &mut self.shapes);
                true
            }
            _ => false,
        };
        // While tracking, only a window around the predicted subject is segmented.
        self.request.regions.fill(None);
        if placed && tracking {
            for (region, view) in self.request.regions.iter_mut().zip(&self.views) {
                let (x0, y0, x1, y1) = view.raster().prepare(&self.shapes).union;
                if x1 > x0 && y1 > y0 {
                    let m = REGION_MARGIN_PX + (x1 - x0).max(y1 - y0) / 20;
                    *region = Some((
                        x0.saturating_sub(m),
                        y0.saturating_sub(m),
                        (x1 + m).min(view.width()),
                        (y1 + m).min(view.height()),
                    ));
                }
            }
        }
        self.request.shape_prior.clear();
        if placed && self.refine_masks {
            // At most MAX_SHAPES shapes, as the humanoid has: the copy cannot overflow.
            for shape in self.shapes.iter().take(self.request.shape_prior.capacity()) {
                let _ = self.request.shape_prior.push(*shape);
            }
        }
        Plan {
            started_us,
            prediction,
            drop_prediction,
            prior,
        }
    }

    /// Tracks one frame set from its segmented views (`views[c]` for camera c, as the
    /// segmentation stage answered [`request`](Self::request); planned now if it was not).
    pub fn track(&mut self, views: &[SegmentedView]) -> TrackOutput {
        let plan = match self.plan.take() {
            Some(plan) => plan,
            None => self.plan_next(),
        };
        accept_views(&mut self.views, views, self.min_area, self.parallel);
        let usable = usable_views(&self.views);
        let segment_ms = self.clock.now_us().saturating_sub(plan.started_us) as f64 / 1e3;
        let deadline = self.budget.map(|b| plan.started_us + b.as_micros() as u64);
        let mut out = self.fit(
            plan.prediction,
            plan.drop_prediction,
            plan.prior.as_ref(),
            usable,
            deadline,
        );
        out.segment_ms = segment_ms;
        self.pending_prior = Some((out.status, out.pose, out.initialised));
        if !self.defer_prior {
            self.settle();
        }
        out
    }

    /// Feeds the last frame set's pose to the motion prior (its database search prepares the
    /// next prediction). [`track`](Self::track) does this itself unless
    /// [`set_defer_prior`](Self::set_defer_prior) is on; then the caller calls it once the pose
    /// is on its way, keeping the search off the latency path. Nothing happens when there is
    /// nothing pending.
    pub fn settle(&mut self) {
        let Some((status, pose, initialised)) = self.pending_prior.take() else {
            return;
        };
        if let Some(mp) = &mut self.prior {
            if initialised {
                mp.reset();
            }
            match status {
                PoseStatus::Tracked | PoseStatus::Degraded => mp.observe(&pose),
                PoseStatus::Predicted => mp.advance(),
                PoseStatus::Lost => mp.reset(),
            }
        }
    }

    /// Gives each frame set at most `budget` from its plan ([`request`](Self::request)):
    /// ICP stops before an iteration that would end later (at least one always runs) and the
    /// pose is flagged DEGRADED. `None` (the default): iterations are bounded only by
    /// `tracker.max_iterations`. The initialisation is never cut.
    pub fn set_budget(&mut self, budget: Option<std::time::Duration>) {
        self.budget = budget;
    }

    /// Spreads the (re-)initialisation over [`INIT_FRAME_SETS`](super::init::INIT_FRAME_SETS)
    /// frame sets, a bounded share of its work each (`true`, the default: what a real-time
    /// loop needs, and what `run` does at any pace, so a replay tracks as the live run did),
    /// or does it all in the frame set that needs it (`false`: `eval --init-at-once`).
    pub fn set_spread_initialisation(&mut self, on: bool) {
        self.spread_initialisation = on;
    }

    /// Takes the budget's time from `clock` (the host's monotonic clock by default).
    pub fn set_clock(&mut self, clock: SharedClock) {
        self.clock = clock;
    }

    /// Leaves the motion prior's update of each frame set to [`settle`](Self::settle).
    pub fn set_defer_prior(&mut self, on: bool) {
        self.defer_prior = on;
    }

    /// Fits, predicts or initialises once the views are segmented; ICP starts no iteration
    /// that would end after `deadline`.
    fn fit(
        &mut self,
        prediction: Option<Pose>,
        drop_prediction: Option<Pose>,
        prior: Option<&PriorTerm>,
        usable: usize,
        deadline: Option<u64>,
    ) -> TrackOutput {
        let fallback = drop_prediction.or(self.last);
        if usable < self.min_views {
            return match fallback {
                Some(pose) if self.last.is_some() => {
                    self.advance(pose, true);
                    self.output(
                        pose,
                        PoseStatus::Predicted,
                        usable,
                        IcpReport::default(),
                        0.0,
                    )
                }
                _ => self.lost_output(usable),
            };
        }
        self.fitted_views = usable;
        let Some(seed) = prediction.filter(|_| self.last.is_some()) else {
            return self.initialise(usable);
        };
        let mut pose = seed;
        self.icp
            .set_deadline(deadline.map(|d| (d, self.clock.clone())));
        let report = self.icp.refine(&self.model, &self.views, &mut pose, prior);
        self.icp.set_deadline(None);
        let overlap = self
            .init
            .overlap(&self.model, &self.views, &pose, CHECK_STEP);
        if overlap < SUSPECT_OVERLAP {
            self.suspect += 1;
            if self.suspect >= LOST_AFTER {
                // Lost: forget the track and find the subject again.
                self.last = None;
                self.previous = None;
                self.suspect = 0;
                return self.initialise(usable);
            }
        } else {
            self.suspect = 0;
        }
        // A pose replaced by another hypothesis (turned round, a limb swapped or twisted) is
        // no motion: the next prediction must not carry the jump on as velocity.
        let mut jumped = false;
        if let Some(turned) = self.check_heading(&pose) {
            pose = turned;
            jumped = true;
        }
        // An ICP run that found too few correspondences measured no residual (its report's
        // rms_px is 0): the average must not take that as a perfect fit.
        let badly_fitted = if report.correspondences > 0 {
            self.residual.observe(report.rms_px)
        } else {
            self.residual.is_suspect()
        };
        // A fit that stays poor is searched for a better one nearby (limbs swapped, turned).
        let mut overlap = overlap;
        let verdict = if report.budget_cut {
            Verdict::Keep
        } else {
            self.recovery.check(
                &self.model,
                &self.views,
                &mut self.icp,
                &mut self.init,
                Fit {
                    pose: &pose,
                    overlap,
                    poor_residual: badly_fitted,
                },
            )
        };
        match verdict {
            Verdict::Keep | Verdict::Searching => {}
            Verdict::Replace(better, score) => {
                pose = better;
                overlap = score;
                jumped = true;
                self.residual.restart();
            }
            Verdict::Reinitialise => {
                self.last = None;
                self.previous = None;
                self.suspect = 0;
                return self.initialise(usable);
            }
        }
        // A bent forearm turned the wrong way round its upper arm is one the views can settle.
        let mut twisted = false;
        if verdict == Verdict::Keep && !report.budget_cut {
            if let Some(better) = self
                .twist
                .check(&self.model, &self.views, &mut self.icp, &pose)
            {
                pose = better;
                overlap = self
                    .init
                    .overlap(&self.model, &self.views, &pose, CHECK_STEP);
                jumped = true;
                twisted = true;
            }
        }
        self.advance(pose, !jumped);
        let status = if usable < self.views.len()
            || overlap < SUSPECT_OVERLAP
            || report.budget_cut
            || report.correspondences == 0
            || badly_fitted
            || verdict != Verdict::Keep
            || twisted
        {
            PoseStatus::Degraded
        } else {
            PoseStatus::Tracked
        };
        // The body's dimensions from this fit (only while calibrating, never when time is
        // short or the fit is being searched).
        if !report.budget_cut
            && verdict == Verdict::Keep
            && self
                .calibration
                .observe(&mut self.model, &mut self.icp, &self.views, &pose, overlap)
        {
            self.init.refresh(&self.model);
        }
        self.output(pose, status, usable, report, overlap)
    }

    /// Silhouettes barely tell front from back, so a fresh track may face backwards. People in
    /// a capture volume walk forwards: once the subject has covered some ground soon after an
    /// initialisation (within the last [`HEADING_WINDOW`] frame sets, or since the
    /// initialisation's first provisional pose; "soon" counts the sets it moves in), a heading
    /// more than 135° from the direction of travel is turned around, and turned around with the
    /// legs swapped, each refitted, the better by score kept ([`Initialiser::turned_around`];
    /// once per initialisation; sideways motion such as a cartwheel is left alone). Returns the
    /// turned pose.
    fn check_heading(&mut self, pose: &Pose) -> Option<Pose> {
        let last = self
            .recent_count
            .checked_sub(1)
            .map(|k| self.recent_roots[k % HEADING_WINDOW]);
        if last.is_none_or(|l| (pose.root_translation() - l).length() >= HEADING_STILL_STEP_M) {
            self.since_init += 1;
        }
        let oldest = self.remember_root(pose)?;
        if self.heading_checked || self.since_init > HEADING_CHECK_FRAMES {
            return None;
        }
        // The last window's travel, or, for a subject slower than that, the travel since the
        // initialisation began.
        let travel = [oldest, self.first_root]
            .map(|from| (pose.root_translation() - from).with_y(0.0))
            .into_iter()
            .find(|t| t.length() >= HEADING_MIN_TRAVEL)?;
        self.heading_checked = true;
        if !faces_against(pose, travel) {
            return None;
        }
        Some(
            self.init
                .turned_around(&self.model, &self.views, &mut self.icp, pose),
        )
    }

    /// Whether the track's facing is settled: the initialisation compared the body turned
    /// round with its winner (three usable views or more), or the heading check has compared
    /// it with the subject's travel, or its window has passed. Until then a fit is a guess
    /// between two poses the views cannot tell apart (two views of a subject standing still:
    /// the vivid loopback's held first frame was fitted facing backwards for 50 frame sets),
    /// and it is reported DEGRADED, never TRACKED.
    fn facing_settled(&self) -> bool {
        self.init.compared_both_facings()
            || self.heading_checked
            || self.since_init > HEADING_CHECK_FRAMES
    }

    /// Puts `pose`'s root into the ring of recent positions; returns the oldest one it held
    /// ([`HEADING_WINDOW`] frame sets ago once full, before that the first since the
    /// initialisation began: a short recording, or a runner, covers the distance in fewer).
    fn remember_root(&mut self, pose: &Pose) -> Option<DVec3> {
        let k = self.recent_count % HEADING_WINDOW;
        let oldest = if self.recent_count >= HEADING_WINDOW {
            Some(self.recent_roots[k])
        } else {
            (self.recent_count > 0).then_some(self.recent_roots[0])
        };
        if self.recent_count == 0 {
            self.first_root = pose.root_translation();
        }
        self.recent_roots[k] = pose.root_translation();
        self.recent_count += 1;
        oldest
    }

    /// One frame set's share of the (re-)initialisation: its provisional poses DEGRADED (LOST
    /// when the best so far overlaps the silhouettes too little), until it has found the
    /// subject.
    fn initialise(&mut self, usable: usize) -> TrackOutput {
        if !self.init.in_progress() {
            // A new initialisation: the heading is checked again, on the positions from here.
            self.recent_count = 0;
            self.since_init = 0;
            self.heading_checked = false;
        }
        let step = if self.spread_initialisation {
            self.init.step(&self.model, &self.views, &mut self.icp)
        } else {
            match self
                .init
                .initialise(&self.model, &self.views, &mut self.icp)
            {
                Some((pose, overlap)) => InitStep::Found(pose, overlap),
                None => InitStep::Failed,
            }
        };
        match step {
            InitStep::Found(mut pose, found_overlap) if found_overlap >= SUSPECT_OVERLAP => {
                // The search's pose fitted to this frame set's views as any tracked pose is:
                // the iterations and residual reported are a measurement's, never zero.
                let report = self.icp.refine(&self.model, &self.views, &mut pose, None);
                // The provisional poses may already show which way the subject walks.
                if let Some(turned) = self.check_heading(&pose) {
                    pose = turned;
                }
                let overlap = self
                    .init
                    .overlap(&self.model, &self.views, &pose, CHECK_STEP);
                self.last = Some(pose);
                self.previous = None;
                self.suspect = 0;
                self.residual.restart();
                self.recovery.restart();
                let status = if usable < self.views.len()
                    || report.correspondences == 0
                    || overlap < SUSPECT_OVERLAP
                {
                    PoseStatus::Degraded
                } else {
                    PoseStatus::Tracked
                };
                let mut out = self.output(pose, status, usable, report, overlap);
                out.initialised = true;
                out
            }
            InitStep::Provisional(pose, overlap) if overlap >= SUSPECT_OVERLAP => {
                // Not yet the track: the initialisation goes on in the next frame set. The
                // iterations reported are the ones the search ran on this set's views.
                let report = IcpReport {
                    iterations: self.init.iterations(),
                    ..IcpReport::default()
                };
                // Its root is where the subject is, whichever way it faces.
                self.remember_root(&pose);
                self.output(pose, PoseStatus::Degraded, usable, report, overlap)
            }
            _ => self.lost_output(usable),
        }
    }

    /// Records `pose` as the last one. A pose that does not continue the motion (`continuous`
    /// false: another hypothesis replaced the fit) starts the next prediction without
    /// velocity; the jump to it is no motion.
    fn advance(&mut self, mut pose: Pose, continuous: bool) {
        // Keep the root's rotation vector continuous with the last pose (no jump of 2π at
        // angle π). Ball joints keep the principal form their per-component limits assume.
        if let Some(last) = &self.last {
            let (p, r) = (last.root_rotation(), pose.root_rotation());
            let angle = r.length();
            if angle > 1e-9 {
                let alt = r / angle * (angle - std::f64::consts::TAU);
                if (alt - p).length_squared() < (r - p).length_squared() {
                    pose.set_root_rotation(alt);
                }
            }
        }
        self.previous = if continuous { self.last } else { None };
        self.last = Some(pose);
    }

    fn lost_output(&self, usable: usize) -> TrackOutput {
        let pose = self
            .last
            .unwrap_or_else(|| Pose::zero(&self.model.skeleton));
        self.output(pose, PoseStatus::Lost, usable, IcpReport::default(), 0.0)
    }

    fn output(
        &self,
        pose: Pose,
        status: PoseStatus,
        views_used: usize,
        report: IcpReport,
        overlap: f64,
    ) -> TrackOutput {
        let finite = pose.is_finite();
        let status = match status {
            _ if !finite => PoseStatus::Lost,
            PoseStatus::Tracked if !self.facing_settled() => PoseStatus::Degraded,
            s => s,
        };
        TrackOutput {
            pose: if finite {
                pose
            } else {
                Pose::zero(&self.model.skeleton)
            },
            status,
            views_used,
            iterations: report.iterations,
            rms_px: if report.rms_px.is_finite() {
                report.rms_px
            } else {
                0.0
            },
            overlap,
            initialised: false,
            segment_ms: 0.0,
            budget_cut: report.budget_cut,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_tracker() -> Tracker {
        Tracker::new(&rig_config::default_rig().unwrap()).unwrap()
    }

    /// The rest pose with its root at `x` along the floor, 0.9 m up.
    fn standing_at(sk: &Skeleton, x: f64) -> Pose {
        let mut p = Pose::zero(sk);
        p.set_root_translation(DVec3::new(x, 0.9, 0.0));
        p
    }

    #[test]
    fn a_pose_that_replaced_the_fit_carries_no_velocity_into_the_prediction() {
        let mut tracker = default_tracker();
        let sk = tracker.model().skeleton.clone();
        let at = |x: f64| standing_at(&sk, x);
        tracker.reset_to(at(0.0));
        tracker.advance(at(0.1), true);
        let moving = tracker.predict().unwrap().root_translation().x;
        assert!(
            moving > 0.1 + 1e-6,
            "a continued motion is carried on: {moving}"
        );
        // A replaced pose 0.5 m on (a candidate adopted, the body turned round): predicted
        // where it is, not 0.35 m further.
        tracker.advance(at(0.6), false);
        let replaced = tracker.predict().unwrap().root_translation().x;
        assert!((replaced - 0.6).abs() < 1e-9, "{replaced}");
    }

    #[test]
    fn a_knee_and_on_three_views_or_more_the_root_s_translation_are_predicted_with_all_of_their_velocity(
    ) {
        let mut tracker = default_tracker();
        let sk = tracker.model().skeleton.clone();
        let dof = |name: &str| sk.dof_start_of(name).unwrap();
        let (knee, elbow, hip) = (dof("left_knee"), dof("left_elbow"), dof("left_hip"));
        // Knee and elbow flexions and the hip's swing, each 0.1 rad on from one set to the
        // next (the knee and elbow bending from 0.3 rad), the body 5 cm along x.
        let at = |t: f64| {
            let mut p = Pose::zero(&sk);
            p.set_root_translation(DVec3::new(0.05 * t, 0.9, 0.0));
            p.values_mut()[knee] = -0.3 - 0.1 * t;
            p.values_mut()[elbow] = 0.3 + 0.1 * t;
            p.values_mut()[hip] = 0.1 * t;
            p
        };
        tracker.reset_to(at(0.0));
        tracker.advance(at(1.0), true);
        let next = tracker.predict().unwrap();
        let moved = |k: usize| next.values()[k] - at(1.0).values()[k];
        assert!((moved(knee) + 0.1).abs() < 1e-9, "knee {}", moved(knee));
        assert!((moved(elbow) - 0.07).abs() < 1e-9, "elbow {}", moved(elbow));
        assert!((moved(hip) - 0.07).abs() < 1e-6, "hip {}", moved(hip));
        // The root's translation: all of its velocity after a fit on four views, 0.7 of it
        // after one on two.
        assert!(
            (moved(0) - 0.035).abs() < 1e-9,
            "root x, no fit yet {}",
            moved(0)
        );
        for (views, expected) in [(4, 0.05), (2, 0.035)] {
            tracker.fitted_views = views;
            let moved = tracker.predict().unwrap().values()[0] - at(1.0).values()[0];
            assert!(
                (moved - expected).abs() < 1e-9,
                "root x after {views} views: {moved}"
            );
        }
    }

    #[test]
    fn a_fresh_track_facing_against_a_slow_walk_after_standing_still_is_turned_round() {
        let mut tracker = default_tracker();
        let sk = tracker.model().skeleton.clone();
        // Facing +x; after the initialisation it stands still for 200 frame sets (more than
        // HEADING_CHECK_FRAMES), then goes 4 mm a set: 8 cm over the window, under the least
        // travel; 12 cm from where it stood after 30 sets.
        let at = |x: f64| standing_at(&sk, x);
        for (direction, against) in [(-1.0, true), (1.0, false)] {
            tracker.recent_count = 0;
            tracker.since_init = 0;
            tracker.heading_checked = false;
            for _ in 0..200 {
                assert!(tracker.check_heading(&at(0.0)).is_none());
            }
            let turned = (1..=40).find_map(|k| {
                let x = direction * 0.004 * f64::from(k);
                tracker.check_heading(&at(x)).map(|p| (k, p))
            });
            match turned {
                Some((k, pose)) => {
                    assert!(against, "turned while facing the way it goes");
                    assert_eq!(k, 30, "turned once 12 cm from where it stood");
                    let forward = rotvec_to_quat(pose.root_rotation()) * DVec3::X;
                    assert!(forward.x < -0.9, "faces the travel now: {forward}");
                }
                None => assert!(!against, "a track facing backwards was left so"),
            }
            assert!(tracker.heading_checked);
        }
    }
}
