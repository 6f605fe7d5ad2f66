//! Silhouette ICP on the twist chain: each iteration projects the model's contour into every
//! usable view, pairs contour points with image silhouette contour points in both directions,
//! turns each image point into its camera ray (a Plücker line), linearises the point-to-line
//! constraints over the root twist and every joint DoF, and takes one Levenberg–Marquardt step.
//!
//! Correspondences (documented choice):
//! - forward: each model contour point to the nearest image boundary pixel, by the distance
//!   transform's nearest-pixel index, kept within [`IcpSettings::gate_px`] when the two outline
//!   normals agree (cosine ≥ [`IcpSettings::min_normal_cos`]);
//! - reverse: each image contour sample to the nearest model contour point with an agreeing
//!   normal within the gate, so silhouette parts the model does not yet explain (an arm the model
//!   holds too low) pull the model towards them;
//! - skin (colour frames): the outline of the skin inside the silhouette
//!   ([`super::evidence::ViewEvidence::skin_samples`]) is matched the same two ways, but only to
//!   the contour points of the parts a person's skin shows (head, forearms, hands), so a hand
//!   beside the trousers pulls the model's hand, not the thigh's outline.
//!
//! While tracking, a one-sided self-penetration term keeps the limbs out of the trunk and each
//! other ([`super::collision`]): silhouettes say nothing about an arm held inside the torso's
//! outline.
//!
//! Both give a pair (model point X on joint k, image ray L), and the constraint is the seed's
//! X × n − m = 0, scaled by focal length over depth so residuals are in pixels, its part along
//! the outline weighed less than the part across it ([`IcpSettings::tangential_weight`]: the
//! point-to-plane idea, which converges in fewer steps), with Huber weights. The update
//! parametrisation avoids gimbal lock: the root moves by a world twist about its own position,
//! ball joints by a local so(3) increment, hinges by their angle; the result is clamped to the
//! joint limits.

use super::collision::{self, SelfCollision};
use super::contour::{model_contour, ContourPoint, MAX_CONTOUR_POINTS};
use super::evidence::{usable_views, ViewEvidence};
use super::solver::NormalEquations;
use crate::body::{BodyModel, JointKind, PlacedShape, Pose, MAX_DOF, MAX_JOINTS};
use crate::clock::SharedClock;
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use crate::geometry::PluckerLine;
use glam::{DAffine3, DQuat, DVec3};

/// Fewest correspondences for a step (34 unknowns, two equations each, with room to spare).
pub const MIN_CORRESPONDENCES: usize = 40;
/// Side of the grid cells used to find the nearest model point of an image sample, pixels.
const GRID_CELL_PX: usize = 8;
/// Scale of the prior term: a unit prior weight makes a 0.1 rad deviation cost one square
/// pixel per correspondence.
const PRIOR_PX2_PER_RAD2: f64 = 100.0;

/// ICP parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpSettings {
    /// Most iterations (each one linearisation and one solve).
    pub max_iterations: u32,
    /// Correspondences farther apart than this are rejected, pixels.
    pub gate_px: f64,
    /// Least cosine between the model and image outline normals of a correspondence.
    pub min_normal_cos: f64,
    /// How far along its normal a model outline point whose nearest image outline pixel faces
    /// the other way looks for its own ([`ViewEvidence::outline_along`]), pixels; 0: the
    /// point is left unmatched. About a thin limb's width: a shin or forearm is 6–10 px wide
    /// in the default rigs' views, and farther the walk reaches other parts' outlines.
    pub outline_search_px: f64,
    /// The rays of outline matches pass half a pixel out from the boundary pixel's centre,
    /// where the outline lies ([`ViewEvidence::outline_ray`]); false: through the centre.
    pub outline_subpixel: bool,
    /// Huber threshold of the robust weights, pixels.
    pub huber_px: f64,
    /// Absolute damping (px² per unit²): keeps DoF the views do not observe where they are.
    /// With fewer usable views than [`full_damping_views`](Self::full_damping_views), their
    /// share of it ([`IcpSettings::damping_share`]).
    pub damping: f64,
    /// Usable views from which [`damping`](Self::damping) applies in full; 0: always in full.
    /// The tracking's damping is a trust region tuned on four- and eight-camera rigs: with
    /// fewer views there are fewer correspondences to outweigh it, and the fit lags the
    /// motion (on the vivid loopback's two cameras the knees trailed a swing by up to 30°;
    /// knee error 6.2° at full damping, 4.7° at half: BENCHMARKS.md, session 24). More views
    /// get no less: half the damping on `sim-4cam` lost the cartwheel's arms.
    pub full_damping_views: usize,
    /// Iterations stop when no value moves by more than this (metres or radians).
    pub convergence: f64,
    /// Keep the limbs out of the body (see [`collision`]): while tracking, where a limb the
    /// silhouettes lose would otherwise sink into the torso. Off for the initialisation's
    /// long, lightly damped refinements from coarse candidates, whose limbs start anywhere
    /// and must be free to cross the body on the way (with it, a leaning start with the
    /// arms raised on sim-8cam was fitted with one arm down, 115 mm off).
    pub self_collision: bool,
    /// Weight of a match of the model's interior contour points (a part seen in front of
    /// another) to the colour edges inside the silhouette ([`ViewEvidence::edges`]),
    /// relative to an outline match; 0: not matched.
    pub interior_weight: f64,
    /// Which matches of the model's skin parts (forearms, hands, head) to the outline of the
    /// skin inside the silhouette ([`ViewEvidence::skin_samples`]) are made.
    pub skin: SkinMatches,
    /// Keep every step (ICP proper): the correspondences are found again each iteration, so a
    /// small rise of the cost per correspondence is no sign of a bad step, and undoing it with
    /// ten times the damping stalls a weakly observed joint (a knee a few pixels off) for the
    /// rest of the frame set. False: Levenberg–Marquardt's guard, a step that raises the cost
    /// is undone (the initialisation's long, lightly damped refinements, whose big steps can
    /// overshoot). A non-finite pose is never kept.
    pub keep_every_step: bool,
    /// Stiffness pulling the chest's and the neck's rotations about the body's long axis (the
    /// spine and the head turned) towards none, px² per rad² per correspondence: silhouettes
    /// barely see them, and left free they wander, the pelvis turned the other way to match.
    pub axial_rotation_stiffness: f64,
    /// Weight of a correspondence's residual along the outline, against 1 across it (0–1):
    /// the distance of a model outline point to its image ray has a part along the outline's
    /// normal, which is what a wrong pose shows, and a part along the outline, which mostly
    /// says where on the outline the nearest pixel happened to be. Full weight on that part
    /// holds back the moves that slide points along the outline; 1 keeps the point-to-line
    /// distance as it is.
    pub tangential_weight: f64,
}

/// Which correspondences the skin's outline gives (see the module's notes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkinMatches {
    /// None: the silhouette alone.
    Off,
    /// Each skin outline sample with the nearest contour point of a skin part: skin the model
    /// does not explain pulls the nearest forearm, hand or head.
    Reverse,
    /// Reverse, and each skin part's contour point with the nearest skin outline pixel that
    /// is its own (mutual).
    Both,
}

impl IcpSettings {
    /// The share of [`damping`](Self::damping) a fit on `usable_views` views uses: their
    /// number over [`full_damping_views`](Self::full_damping_views), at most 1 (at least one
    /// view's).
    pub fn damping_share(&self, usable_views: usize) -> f64 {
        if self.full_damping_views == 0 {
            return 1.0;
        }
        usable_views.clamp(1, self.full_damping_views) as f64 / self.full_damping_views as f64
    }

    /// Frame-to-frame tracking: few iterations, strong damping. The damping acts as a trust
    /// region around the prediction: joints the views barely constrain (an arm against the
    /// torso) move only as far as the evidence pushes them within the frame's iterations.
    pub fn tracking(max_iterations: u32) -> Self {
        IcpSettings {
            max_iterations,
            gate_px: 24.0,
            min_normal_cos: 0.5,
            // 6 px: a model edge a few pixels inside a thin image limb is nearest to the
            // limb's far edge; matched to its own, the suite's MPJPE median went 25.4 → 24.0
            // mm, knee 4.94 → 4.79° (with the gate, 24 px, sim-4cam cartwheel seed 1 lost its
            // arms, pck50 0.89 → 0.35; BENCHMARKS.md, session 19).
            outline_search_px: 6.0,
            // The outline where it lies: suite MPJPE median 24.0 → 22.9 mm, knee 4.03 →
            // 3.67°, 89 of the 93 runs closer; held out 19.0 → 18.3 mm, 31 of 32 closer
            // (BENCHMARKS.md, session 20).
            outline_subpixel: true,
            huber_px: 2.0,
            damping: 3.0e4,
            full_damping_views: 4,
            // 4·10⁻³ (rad or m, the largest DoF step): 6.7 iterations a frame set on average
            // instead of 8, for +0.1° knee error on the long walk (BENCHMARKS.md).
            convergence: 4e-3,
            self_collision: true,
            interior_weight: 1.0,
            skin: SkinMatches::Both,
            keep_every_step: true,
            // The mesh subject's chest and head were turned 0.5–1 rad against a truth within
            // ±0.4 (the pelvis turned the other way to match): 2 took sim-4cam's run median pck50
            // 0.18 → 0.78, jog MPJPE 21.9 → 20.4 mm, knee 4.97 → 4.45° (cartwheel 27.4 →
            // 27.9 mm; BENCHMARKS.md, session 21).
            axial_rotation_stiffness: 2.0,
            // 0.7 here and 0.5 in the initialisation's and the recovery's refinements: the
            // suite's MPJPE median 19.6 → 18.0 mm, knee 3.01 → 2.74°, 83 of 93 runs closer;
            // held out 17.0 → 15.6 mm (sim-4cam cartwheel worse: 28.2 → 31.8 mm). 0.5 here too
            // lost sim-4cam cartwheel seed 4 and put the walks' elbows 1–2° off (BENCHMARKS.md,
            // session 22).
            tangential_weight: 0.7,
        }
    }

    /// (Re-)initialisation from a coarse candidate: more iterations, light damping, so large
    /// offsets are crossed in a few big steps.
    pub fn initialisation() -> Self {
        IcpSettings {
            max_iterations: 40,
            damping: 100.0,
            // Light already: no trust region to loosen.
            full_damping_views: 0,
            convergence: 1e-4,
            self_collision: false,
            // Edges inside the silhouette are local evidence: a coarse candidate's limbs are
            // far from theirs, and the nearest one misleads. (On here too, with a threshold of
            // 60, the suite's sim-8cam cartwheel median went 40 → 55 mm; off here at 100, 34.)
            interior_weight: 0.0,
            // The skin's outline, unlike those edges, says which part it belongs to: its
            // reverse matches here too took the suite's pck50 mean 0.791 → 0.856 (elbow 8.6° →
            // 6.5°); the forward ones as well lost a start leaning with the arms raised on
            // sim-8cam (22 → 100 mm), and the reverse ones left out lost a crouching start on
            // sim-4cam (42 → 78 mm; BENCHMARKS.md, session 17).
            skin: SkinMatches::Reverse,
            keep_every_step: false,
            // A coarse candidate's outline is far from its own: the walk along the normal
            // found other parts' outlines (a start leaning with the arms raised on sim-8cam
            // was fitted 99 mm off, against 23 mm without it).
            outline_search_px: 0.0,
            // Here too, the initialisations of the suite's run (a sprinter, 48 frame sets)
            // ended elsewhere: sim-4cam median pck50 0.583 → 0.146, sim-8cam 0.792 → 0.677
            // (session 19).
            outline_subpixel: false,
            // A coarse candidate's points are far from their place along the outline too: jog
            // and run start nearer (the suite's sim-4cam jog pck50 worst 0.93 → 0.95).
            tangential_weight: 0.5,
            ..Self::tracking(40)
        }
    }
}

impl Default for IcpSettings {
    fn default() -> Self {
        Self::tracking(8)
    }
}

/// A soft prior: weight × (Θ − Θ_pred) on every joint DoF (the root is left free).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PriorTerm {
    /// The predicted pose Θ_pred.
    pub pose: Pose,
    /// The rig file's prior weight (dimensionless).
    pub weight: f64,
}

/// What one ICP run did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IcpReport {
    /// Iterations run.
    pub iterations: u32,
    /// Correspondences in the last linearisation.
    pub correspondences: usize,
    /// Root-mean-square residual of the last linearisation, pixels.
    pub rms_px: f64,
    /// True when the last step moved nothing by more than the convergence threshold.
    pub converged: bool,
    /// True when the deadline ([`Icp::set_deadline`]) stopped the iterations before they
    /// converged.
    pub budget_cut: bool,
}

/// One explicit point-to-line correspondence (for callers that bring their own matches).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correspondence {
    /// The model point at the current pose, world coordinates, metres.
    pub world: DVec3,
    /// The joint carrying it.
    pub joint: usize,
    /// The image ray it must lie on.
    pub line: PluckerLine,
    /// The camera centre (for the depth that turns metres into pixels).
    pub centre: DVec3,
    /// The camera's focal length, pixels.
    pub focal_px: f64,
}

/// How one DoF moves a point attached below it.
#[derive(Debug, Clone, Copy)]
enum DofMotion {
    RootTranslation(usize),
    RootRotation(usize),
    Ball { joint: usize, axis: usize },
    Hinge { joint: usize, axis: DVec3 },
}

/// The model at the linearisation point: what every lane reads.
struct Linearisation {
    settings: IcpSettings,
    dofs: usize,
    motions: [DofMotion; MAX_DOF],
    /// For each joint, the pose columns that move points attached to it.
    columns: [[usize; MAX_DOF]; MAX_JOINTS],
    column_counts: [usize; MAX_JOINTS],
    shapes: Vec<PlacedShape>,
    transforms: [DAffine3; MAX_JOINTS],
    /// The world twist (ω, c) of every DoF at the linearisation point: a point X below it
    /// moves with velocity ω × X + c per unit of the DoF.
    twists: [[f64; 6]; MAX_DOF],
    grid_width: usize,
    grid_height: usize,
}

/// The per-view grid of model contour points (heads of per-cell lists), for the reverse
/// correspondences' nearest-point search.
pub(crate) struct Grid {
    head: Vec<u16>,
    next: Vec<u16>,
}

/// Per joint, Σ w AᵀA and Σ w Aᵀr of its constraints, A the 3×6 derivative of a residual by a
/// world twist (ω, c) moving the point: folded into the normal equations through the twists
/// of the joint's chain once per linearisation, instead of per constraint.
pub(crate) struct JointSums {
    m: [[[f64; 6]; 6]; MAX_JOINTS],
    b: [[f64; 6]; MAX_JOINTS],
    used: [bool; MAX_JOINTS],
    cost: f64,
    rows: usize,
}

impl JointSums {
    fn new() -> Self {
        JointSums {
            m: [[[0.0; 6]; 6]; MAX_JOINTS],
            b: [[0.0; 6]; MAX_JOINTS],
            used: [false; MAX_JOINTS],
            cost: 0.0,
            rows: 0,
        }
    }

    fn reset(&mut self) {
        self.used = [false; MAX_JOINTS];
        self.cost = 0.0;
        self.rows = 0;
    }

    /// Adds one constraint's rows to its joint's sums.
    fn add(&mut self, joint: usize, row: &Row) {
        if joint >= MAX_JOINTS {
            return;
        }
        let (m, b) = (&mut self.m[joint], &mut self.b[joint]);
        if !self.used[joint] {
            *m = [[0.0; 6]; 6];
            *b = [0.0; 6];
            self.used[joint] = true;
        }
        let (a, r, weight) = (&row.a, row.r, row.weight);
        for p in 0..6 {
            let (a0, a1, a2) = (a[0][p] * weight, a[1][p] * weight, a[2][p] * weight);
            b[p] += a0 * r.x + a1 * r.y + a2 * r.z;
            for q in p..6 {
                m[p][q] += a0 * a[0][q] + a1 * a[1][q] + a2 * a[2][q];
            }
        }
        self.cost += weight * r.length_squared();
        self.rows += 3;
    }
}

/// One point-to-line constraint at the linearisation point.
pub(crate) struct Row {
    /// The residual X × n − m scaled to pixels, its part along the outline weighed by
    /// [`IcpSettings::tangential_weight`].
    pub r: DVec3,
    /// The Huber weight.
    pub weight: f64,
    /// The robust cost.
    pub rho: f64,
    /// The residual's derivative by a world twist (ω, c) moving the point; its last three
    /// columns are the derivative by a translation of the point.
    pub a: [[f64; 6]; 3],
}

/// What one thread writes while linearising its share of the views.
struct Lane {
    eq: NormalEquations,
    grid: Grid,
    sums: JointSums,
}

impl Lane {
    fn reset(&mut self) {
        self.eq.reset();
        self.sums.reset();
    }
}

/// ICP workspace, sized for a body model and a number of views once. The views' constraints
/// are built on two threads (half the views each) when the machine has the cores.
pub struct Icp {
    lin: Linearisation,
    /// One per view: each view is linearised as its own task, so the pool's threads balance
    /// views of different sizes by work stealing; lane 0 ends up with the sum.
    lanes: Vec<Lane>,
    contours: Vec<Vec<ContourPoint>>,
    best_eq: NormalEquations,
    parallel: bool,
    /// No iteration is started that would end after this time on this clock (microseconds;
    /// the real-time loop's per-frame budget); the first always runs.
    deadline: Option<(u64, SharedClock)>,
    /// The limbs kept out of the body (see [`collision`]).
    collision: SelfCollision,
    /// The pose columns of the chest's and the neck's rotation about the long axis (see
    /// [`IcpSettings::axial_rotation_stiffness`]).
    axial_dofs: [Option<usize>; 2],
}

/// Linearises `views` into `lanes` (at least one per view), halving the work recursively
/// across the thread pool (rayon's join: no thread is spawned, nothing allocates); returns the
/// robust cost and correspondence count, with the summed equations in `lanes[0]`.
fn linearise_split(
    lin: &Linearisation,
    lanes: &mut [Lane],
    views: &[ViewEvidence],
    contours: &mut [Vec<ContourPoint>],
) -> (f64, usize) {
    if views.len() <= 1 || lanes.len() < views.len() {
        return lin.linearise_views(&mut lanes[0], views, contours, |_, _| {});
    }
    let mid = views.len() / 2;
    let (lanes_a, lanes_b) = lanes.split_at_mut(mid);
    let (views_a, views_b) = views.split_at(mid);
    let (contours_a, contours_b) = contours.split_at_mut(mid);
    let ((ca, na), (cb, nb)) = rayon::join(
        || linearise_split(lin, lanes_a, views_a, contours_a),
        || linearise_split(lin, lanes_b, views_b, contours_b),
    );
    lanes_a[0].eq.add_equations(&lanes_b[0].eq);
    (ca + cb, na + nb)
}

/// Ball-joint rotation vector after a local increment δ: R ← R · exp(δ).
fn compose_local(r: DVec3, delta: DVec3) -> DVec3 {
    quat_to_rotvec(rotvec_to_quat(r) * rotvec_to_quat(delta))
}

impl Icp {
    /// A workspace for `model` and `views` cameras of `width` × `height` pixels at most.
    pub fn new(
        model: &BodyModel,
        views: usize,
        width: usize,
        height: usize,
        settings: IcpSettings,
    ) -> Self {
        let sk = &model.skeleton;
        let mut motions = [DofMotion::RootTranslation(0); MAX_DOF];
        for (j, joint) in sk.joints().iter().enumerate() {
            let s = joint.dof_start;
            match joint.kind {
                JointKind::Root => {
                    for a in 0..3 {
                        motions[s + a] = DofMotion::RootTranslation(a);
                        motions[s + 3 + a] = DofMotion::RootRotation(a);
                    }
                }
                JointKind::Ball => {
                    for a in 0..3 {
                        motions[s + a] = DofMotion::Ball { joint: j, axis: a };
                    }
                }
                JointKind::Hinge { axis } => motions[s] = DofMotion::Hinge { joint: j, axis },
                JointKind::Fixed => {}
            }
        }
        let mut columns = [[0usize; MAX_DOF]; MAX_JOINTS];
        let mut column_counts = [0usize; MAX_JOINTS];
        let mut chain = [0usize; MAX_JOINTS];
        for j in 0..sk.joints().len() {
            let n = sk.chain(j, &mut chain);
            let mut k = 0;
            for &c in &chain[..n] {
                let joint = &sk.joints()[c];
                for d in 0..joint.kind.dof_count() {
                    columns[j][k] = joint.dof_start + d;
                    k += 1;
                }
            }
            column_counts[j] = k;
        }
        let (gw, gh) = (width.div_ceil(GRID_CELL_PX), height.div_ceil(GRID_CELL_PX));
        let dofs = sk.dof_count();
        let lane = || Lane {
            eq: NormalEquations::new(dofs),
            grid: Grid {
                head: vec![u16::MAX; gw * gh],
                next: vec![u16::MAX; MAX_CONTOUR_POINTS],
            },
            sums: JointSums::new(),
        };
        Icp {
            lin: Linearisation {
                settings,
                dofs,
                motions,
                columns,
                column_counts,
                shapes: Vec::with_capacity(model.shapes.len()),
                transforms: [DAffine3::IDENTITY; MAX_JOINTS],
                twists: [[0.0; 6]; MAX_DOF],
                grid_width: gw,
                grid_height: gh,
            },
            lanes: (0..views.max(1)).map(|_| lane()).collect(),
            contours: (0..views)
                .map(|_| Vec::with_capacity(MAX_CONTOUR_POINTS))
                .collect(),
            best_eq: NormalEquations::new(dofs),
            parallel: views >= 2
                && std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2),
            deadline: None,
            collision: SelfCollision::new(model),
            axial_dofs: ["chest", "neck"].map(|name| {
                let j = sk.joint_index(name)?;
                let joint = &sk.joints()[j];
                // The rotation vector's y: about the bone's own axis at the rest pose.
                matches!(joint.kind, JointKind::Ball).then_some(joint.dof_start + 1)
            }),
        }
    }

    /// Stops [`refine`](Self::refine) before an iteration that would end after `deadline`
    /// (microseconds on its clock; judged by the longest iteration so far); `None`: only
    /// `max_iterations` bounds it.
    pub fn set_deadline(&mut self, deadline: Option<(u64, SharedClock)>) {
        self.deadline = deadline;
    }

    /// The settings in use.
    pub fn settings(&self) -> &IcpSettings {
        &self.lin.settings
    }

    /// Replaces the settings (initialisation runs longer and damps less than tracking).
    pub fn set_settings(&mut self, settings: IcpSettings) {
        self.lin.settings = settings;
    }

    /// Builds constraints on one thread only (`false`), or on two when there are the cores.
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on
            && self.contours.len() >= 2
            && std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2);
    }

    /// Refines `pose` against the usable `views`, with an optional soft prior. `pose` is left
    /// finite: a failed solve keeps the last good pose.
    pub fn refine(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        pose: &mut Pose,
        prior: Option<&PriorTerm>,
    ) -> IcpReport {
        let mut report = IcpReport::default();
        let mut lambda: f64 = 1e-3;
        let mut best_pose = *pose;
        let mut best_cost = f64::INFINITY;
        let mut delta = [0.0f64; MAX_DOF];
        let mut longest = 0u64;
        let mut last_start = self.deadline.as_ref().map_or(0, |(_, c)| c.now_us());
        let damping =
            self.lin.settings.damping * self.lin.settings.damping_share(usable_views(views));
        for it in 0..self.lin.settings.max_iterations {
            if let Some((deadline, clock)) = self.deadline.as_ref().filter(|_| it > 0) {
                let now = clock.now_us();
                longest = longest.max(now.saturating_sub(last_start));
                last_start = now;
                if now + longest > *deadline {
                    report.budget_cut = true;
                    break;
                }
            }
            report.iterations = it + 1;
            let (cost, n, penetration) = self.linearise(model, views, pose, prior);
            if n < MIN_CORRESPONDENCES {
                *pose = best_pose;
                break;
            }
            // Compared per correspondence: the count changes as the model moves.
            let fit = (cost - penetration).max(0.0) / n as f64;
            let cost = cost / n as f64;
            let accepted = cost <= best_cost || self.lin.settings.keep_every_step;
            if accepted {
                best_cost = cost;
                best_pose = *pose;
                self.best_eq.clone_from(&self.lanes[0].eq);
                lambda = (lambda * 0.3).max(1e-6);
                report.correspondences = n;
                // The residual the poor-fit watch reads: the self-penetration term is no
                // measure of how the model fits the images.
                report.rms_px = fit.sqrt();
            } else {
                // The last step made it worse: back to the best pose, damp harder.
                *pose = best_pose;
                lambda *= 10.0;
            }
            if self.best_eq.solve(lambda, damping, &mut delta).is_err() {
                lambda *= 10.0;
                continue;
            }
            let mut next = best_pose;
            self.apply(model, &mut next, &delta);
            if !next.is_finite() {
                *pose = best_pose;
                break;
            }
            *pose = next;
            let moved = delta[..self.lin.dofs]
                .iter()
                .fold(0.0f64, |m, d| m.max(d.abs()));
            // Small steps only mean convergence right after an accepted step; after a
            // rejection they are small because of the damping.
            if accepted && moved < self.lin.settings.convergence {
                report.converged = true;
                break;
            }
        }
        if !pose.is_finite() {
            *pose = best_pose;
        }
        report
    }

    /// One damped Gauss–Newton step of `pose` from explicit correspondences (taken at `pose`);
    /// returns false when the system cannot be solved (the pose is then unchanged).
    pub fn step_with(
        &mut self,
        model: &BodyModel,
        pose: &mut Pose,
        pairs: &[Correspondence],
        lambda: f64,
    ) -> bool {
        crate::body::kinematics::forward_kinematics(
            &model.skeleton,
            pose,
            &mut self.lin.transforms,
        );
        self.lin.compute_twists();
        let lane = &mut self.lanes[0];
        lane.reset();
        for c in pairs {
            let cp = ContourPoint {
                world: c.world,
                pixel: glam::DVec2::ZERO,
                normal: glam::DVec2::X,
                joint: c.joint,
                shape: 0,
                outward: DVec3::ZERO,
                interior: false,
            };
            self.lin
                .constrain(&mut lane.sums, &cp, &c.line, c.centre, c.focal_px);
        }
        self.lin.fold(lane);
        let mut delta = [0.0f64; MAX_DOF];
        if lane
            .eq
            .solve(lambda, self.lin.settings.damping, &mut delta)
            .is_err()
        {
            return false;
        }
        let mut next = *pose;
        self.apply(model, &mut next, &delta);
        if next.is_finite() {
            *pose = next;
        }
        next.is_finite()
    }

    /// Applies an update δ (pose-column order) to `pose` and clamps to the joint limits.
    fn apply(&self, model: &BodyModel, pose: &mut Pose, delta: &[f64]) {
        let sk = &model.skeleton;
        for joint in sk.joints() {
            let s = joint.dof_start;
            let d = |k: usize| delta[s + k];
            match joint.kind {
                JointKind::Root => {
                    pose.set_root_translation(
                        pose.root_translation() + DVec3::new(d(0), d(1), d(2)),
                    );
                    let q = rotvec_to_quat(DVec3::new(d(3), d(4), d(5)))
                        * rotvec_to_quat(pose.root_rotation());
                    pose.set_root_rotation(quat_to_rotvec(q));
                }
                JointKind::Ball => {
                    let v = pose.values_mut();
                    let r = compose_local(
                        DVec3::new(v[s], v[s + 1], v[s + 2]),
                        DVec3::new(d(0), d(1), d(2)),
                    );
                    v[s..s + 3].copy_from_slice(&r.to_array());
                }
                JointKind::Hinge { .. } => pose.values_mut()[s] += d(0),
                JointKind::Fixed => {}
            }
        }
        pose.clamp_to_limits(sk);
    }

    /// Builds the normal equations at `pose` (into lane 0); returns the robust cost, the
    /// number of correspondences, and the self-penetration term's part of the cost.
    fn linearise(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        pose: &Pose,
        prior: Option<&PriorTerm>,
    ) -> (f64, usize, f64) {
        self.lin.prepare(model, pose);
        let lin = &self.lin;
        let count = views.len().min(self.contours.len());
        let (views, contours) = (&views[..count], &mut self.contours[..count]);
        let (mut cost, n) = if self.parallel && count >= 2 {
            linearise_split(lin, &mut self.lanes, views, contours)
        } else {
            lin.linearise_views(&mut self.lanes[0], views, contours, |_, _| {})
        };
        if let Some(prior) = prior {
            let stiffness = prior.weight * PRIOR_PX2_PER_RAD2 * n as f64;
            cost += add_prior(&mut self.lanes[0].eq, model, pose, prior, stiffness);
        }
        let axial = self.lin.settings.axial_rotation_stiffness * n as f64;
        if axial > 0.0 {
            let eq = &mut self.lanes[0].eq;
            let before = eq.cost();
            for d in self.axial_dofs.into_iter().flatten() {
                eq.add_prior(d, axial, pose.values()[d]);
            }
            cost += eq.cost() - before;
        }
        let penetration = if self.lin.settings.self_collision {
            self.add_collisions()
        } else {
            0.0
        };
        (cost + penetration, n, penetration)
    }

    /// Adds the self-penetration rows at the linearisation point (see [`collision`]) to lane
    /// 0; returns their cost.
    fn add_collisions(&mut self) -> f64 {
        let lin = &self.lin;
        let eq = &mut self.lanes[0].eq;
        let before = eq.cost();
        let velocity = |c: usize, x: DVec3| {
            let t = &lin.twists[c];
            DVec3::new(t[0], t[1], t[2]).cross(x) + DVec3::new(t[3], t[4], t[5])
        };
        let mut cols = [0usize; MAX_DOF];
        let mut vals = [0.0f64; MAX_DOF];
        self.collision.violations(
            &lin.shapes,
            &lin.columns,
            &lin.column_counts,
            velocity,
            |shortfall, grad| {
                let mut m = 0;
                for (c, &g) in grad[..lin.dofs].iter().enumerate() {
                    if g != 0.0 {
                        cols[m] = c;
                        vals[m] = g * collision::PX_PER_M;
                        m += 1;
                    }
                }
                eq.add(
                    &cols[..m],
                    &vals[..m],
                    shortfall * collision::PX_PER_M,
                    collision::WEIGHT,
                );
            },
        );
        eq.cost() - before
    }
}

/// The pose's equations after [`Icp::linearise_visiting`], with what they were built from.
pub(crate) struct Linearised<'a> {
    /// The normal equations over the pose's DoF (no prior).
    pub eq: &'a NormalEquations,
    /// The world twist of every DoF (see [`Linearisation::twists`]).
    pub twists: &'a [[f64; 6]; MAX_DOF],
    /// For each joint, the pose columns that move points attached to it.
    pub columns: &'a [[usize; MAX_DOF]; MAX_JOINTS],
    /// How many of each joint's `columns` are used.
    pub column_counts: &'a [usize; MAX_JOINTS],
    /// Correspondences found.
    pub correspondences: usize,
}

impl Icp {
    /// Linearises at `pose` on this thread, as one iteration would (without a prior), and
    /// calls `visit` with every constraint (the model point and its rows); returns the pose's
    /// equations. For estimators that add unknowns of their own (actor calibration).
    pub(crate) fn linearise_visiting(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        pose: &Pose,
        visit: impl FnMut(&ContourPoint, &Row),
    ) -> Linearised<'_> {
        self.lin.prepare(model, pose);
        let lin = &self.lin;
        let lane = &mut self.lanes[0];
        let count = views.len().min(self.contours.len());
        let (_, n) = lin.linearise_views(lane, &views[..count], &mut self.contours[..count], visit);
        Linearised {
            eq: &lane.eq,
            twists: &lin.twists,
            columns: &lin.columns,
            column_counts: &lin.column_counts,
            correspondences: n,
        }
    }
}

impl Linearisation {
    /// The joint transforms, twists and placed shapes at `pose`: the linearisation point.
    fn prepare(&mut self, model: &BodyModel, pose: &Pose) {
        crate::body::kinematics::forward_kinematics(&model.skeleton, pose, &mut self.transforms);
        self.compute_twists();
        self.shapes.clear();
        self.shapes.extend(
            model
                .shapes
                .iter()
                .map(|s| s.placed(&self.transforms[s.joint])),
        );
    }

    /// Adds the constraints of `views` (with their contour buffers) to `lane`'s equations,
    /// which it resets first, and passes each to `visit`; returns the robust cost and the
    /// number of correspondences.
    fn linearise_views(
        &self,
        lane: &mut Lane,
        views: &[ViewEvidence],
        contours: &mut [Vec<ContourPoint>],
        mut visit: impl FnMut(&ContourPoint, &Row),
    ) -> (f64, usize) {
        lane.reset();
        let mut cost = 0.0;
        let mut n = 0usize;
        for (view, contour) in views.iter().zip(contours.iter_mut()) {
            if !view.usable {
                continue;
            }
            model_contour(&view.camera, &self.shapes, contour);
            let f = view.camera.intrinsics.fx;
            let centre = view.camera.centre();
            let sums = &mut lane.sums;
            self.for_each_pair(view, contour, &mut lane.grid, |cp, line| {
                if let Some(row) = self.row(cp, line, centre, f) {
                    sums.add(cp.joint, &row);
                    cost += row.rho;
                    visit(cp, &row);
                }
                n += 1;
            });
        }
        self.fold(lane);
        (cost, n)
    }

    /// Calls `visit` with every correspondence of `view` (model contour `contour`, already
    /// computed at the linearisation point): forward, each model contour point with the nearest
    /// image boundary pixel's ray; reverse, each image contour sample's ray with the nearest
    /// model contour point. Both gated and normal-checked.
    pub(crate) fn for_each_pair(
        &self,
        view: &ViewEvidence,
        contour: &[ContourPoint],
        grid: &mut Grid,
        mut visit: impl FnMut(&ContourPoint, &PluckerLine),
    ) {
        let gate2 = self.settings.gate_px * self.settings.gate_px;
        // Forward: model contour → nearest image boundary pixel; an interior point (a part
        // seen in front of another) → nearest edge inside the silhouette, whose direction
        // has no sign.
        for cp in contour {
            let (x, y) = (cp.pixel.x.floor(), cp.pixel.y.floor());
            if x < 0.0 || y < 0.0 {
                continue;
            }
            let (x, y) = (x as usize, y as usize);
            let found = if cp.interior {
                if self.settings.interior_weight <= 0.0 {
                    continue;
                }
                view.edges.lookup(x, y)
            } else {
                view.boundary.lookup(x, y)
            };
            let Some((d2, (qx, qy))) = found else {
                continue;
            };
            if f64::from(d2) > gate2 {
                continue;
            }
            let Some(nq) = view.normal_at(qx, qy) else {
                continue;
            };
            let cos = nq.dot(cp.normal);
            if cp.interior {
                if cos.abs() < self.settings.min_normal_cos {
                    continue;
                }
                if let Some(line) = view.ray(qx, qy) {
                    visit(cp, &line);
                }
                continue;
            }
            let (qx, qy, nq) = if cos >= self.settings.min_normal_cos {
                (qx, qy, nq)
            } else {
                // The nearest outline pixel faces the other way (the far edge of a thin limb,
                // another part): the outline this point belongs to lies along its normal.
                let Some((x, y)) = view.outline_along(
                    cp.pixel,
                    cp.normal,
                    self.settings.min_normal_cos,
                    self.settings.outline_search_px,
                ) else {
                    continue;
                };
                let Some(n) = view.normal_at(x, y) else {
                    continue;
                };
                (x, y, n)
            };
            if let Some(line) = self.outline_line(view, qx, qy, nq) {
                visit(cp, &line);
            }
        }
        // Reverse: image contour sample → nearest model contour point.
        self.fill_grid(grid, contour);
        for s in view.samples() {
            let p = glam::DVec2::new(s.x as f64 + 0.5, s.y as f64 + 0.5);
            let Some(k) = self.nearest_model_point(grid, contour, p, s.normal, gate2, |_| true)
            else {
                continue;
            };
            if let Some(line) = self.outline_line(view, s.x as usize, s.y as usize, s.normal) {
                visit(&contour[k], &line);
            }
        }
        if self.settings.skin != SkinMatches::Off {
            self.skin_pairs(view, contour, grid, gate2, &mut visit);
        }
        self.clear_grid(grid, contour);
    }

    /// The ray of an outline match at boundary pixel (x, y) with outward normal `normal`.
    fn outline_line(
        &self,
        view: &ViewEvidence,
        x: usize,
        y: usize,
        normal: glam::DVec2,
    ) -> Option<PluckerLine> {
        if self.settings.outline_subpixel {
            view.outline_ray(x, y, normal)
        } else {
            view.ray(x, y)
        }
    }

    /// The skin's correspondences of `view` (the grid filled with `contour`): forward (with
    /// [`SkinMatches::Both`]), each contour point of a skin part with the nearest skin outline
    /// pixel, kept when that pixel's
    /// own nearest skin part is the point's (mutual: without it, on sim-8cam's cartwheel the
    /// hands passing the face were pulled onto its outline, pck50 0.34 against 0.99 on seed
    /// 1); reverse, each skin outline sample with the nearest contour point of a skin part.
    /// Both gated and normal-checked (outward normals, signed).
    fn skin_pairs(
        &self,
        view: &ViewEvidence,
        contour: &[ContourPoint],
        grid: &Grid,
        gate2: f64,
        visit: &mut impl FnMut(&ContourPoint, &PluckerLine),
    ) {
        if view.skin_samples().is_empty() {
            return;
        }
        let skin_part =
            |cp: &ContourPoint| self.shapes.get(cp.shape).is_some_and(|s| s.part.is_skin());
        let forward = self.settings.skin == SkinMatches::Both;
        for cp in contour.iter().filter(|cp| forward && skin_part(cp)) {
            let (x, y) = (cp.pixel.x.floor(), cp.pixel.y.floor());
            if x < 0.0 || y < 0.0 {
                continue;
            }
            let Some((d2, (qx, qy))) = view.skin.lookup(x as usize, y as usize) else {
                continue;
            };
            if f64::from(d2) > gate2 {
                continue;
            }
            let Some(nq) = view.skin_normal_at(qx, qy) else {
                continue;
            };
            if nq.dot(cp.normal) < self.settings.min_normal_cos {
                continue;
            }
            // Mutual: the outline pixel's own nearest skin part must be this point's (a hand
            // near the face is not pulled onto the face's outline).
            let q = glam::DVec2::new(qx as f64 + 0.5, qy as f64 + 0.5);
            let owner = self.nearest_model_point(grid, contour, q, nq, gate2, skin_part);
            if owner.is_none_or(|k| contour[k].joint != cp.joint) {
                continue;
            }
            if let Some(line) = view.ray(qx, qy) {
                visit(cp, &line);
            }
        }
        for s in view.skin_samples() {
            let p = glam::DVec2::new(s.x as f64 + 0.5, s.y as f64 + 0.5);
            let Some(k) = self.nearest_model_point(grid, contour, p, s.normal, gate2, skin_part)
            else {
                continue;
            };
            if let Some(line) = view.ray(s.x as usize, s.y as usize) {
                visit(&contour[k], &line);
            }
        }
    }

    /// The world twists of every DoF from the current joint transforms.
    fn compute_twists(&mut self) {
        let root = self.transforms[0].translation;
        for c in 0..self.dofs {
            let (w, c_vec) = match self.motions[c] {
                DofMotion::RootTranslation(a) => (DVec3::ZERO, DVec3::AXES[a]),
                DofMotion::RootRotation(a) => (DVec3::AXES[a], -DVec3::AXES[a].cross(root)),
                DofMotion::Ball { joint, axis } => {
                    let t = &self.transforms[joint];
                    let w = t.matrix3 * DVec3::AXES[axis];
                    (w, -w.cross(t.translation))
                }
                DofMotion::Hinge { joint, axis } => {
                    let t = &self.transforms[joint];
                    let w = t.matrix3 * axis;
                    (w, -w.cross(t.translation))
                }
            };
            self.twists[c] = [w.x, w.y, w.z, c_vec.x, c_vec.y, c_vec.z];
        }
    }

    /// Folds each joint's 6×6 accumulation into the lane's normal equations through the
    /// twists of the joint's chain: JᵀJ += Tᵀ M T, Jᵀr += Tᵀ b.
    fn fold(&self, lane: &mut Lane) {
        self.fold_sums(&lane.sums, &mut lane.eq);
    }

    /// Folds `sums` into `eq` (see [`fold`](Self::fold)).
    pub(crate) fn fold_sums(&self, sums: &JointSums, eq: &mut NormalEquations) {
        for j in 0..MAX_JOINTS {
            if !sums.used[j] {
                continue;
            }
            let count = self.column_counts[j];
            let cols = &self.columns[j][..count];
            eq.add_projected(cols, &self.twists, &sums.m[j], &sums.b[j]);
        }
        eq.add_cost(sums.cost, sums.rows);
    }
}

/// Adds stiffness·‖Θ − Θ_pred‖² over the joint DoF to `eq`, measured in the update's own
/// coordinates (a ball joint's offset is the local rotation vector from the predicted to the
/// current rotation, not the difference of rotation vectors); returns its cost.
fn add_prior(
    eq: &mut NormalEquations,
    model: &BodyModel,
    pose: &Pose,
    prior: &PriorTerm,
    stiffness: f64,
) -> f64 {
    {
        let before = eq.cost();
        let (current, target) = (pose.values(), prior.pose.values());
        if target.len() < current.len() {
            return 0.0;
        }
        for joint in model.skeleton.joints() {
            let s = joint.dof_start;
            match joint.kind {
                JointKind::Ball => {
                    let q = rotvec_to_quat(DVec3::from_slice(&target[s..s + 3])).inverse()
                        * rotvec_to_quat(DVec3::from_slice(&current[s..s + 3]));
                    let e = quat_to_rotvec(q);
                    for k in 0..3 {
                        eq.add_prior(s + k, stiffness, e[k]);
                    }
                }
                JointKind::Hinge { .. } => eq.add_prior(s, stiffness, current[s] - target[s]),
                JointKind::Root | JointKind::Fixed => {}
            }
        }
        eq.cost() - before
    }
}

impl Linearisation {
    /// Adds one point-to-line constraint to `sums`; returns its robust cost.
    fn constrain(
        &self,
        sums: &mut JointSums,
        cp: &ContourPoint,
        line: &PluckerLine,
        centre: DVec3,
        f: f64,
    ) -> f64 {
        match self.row(cp, line, centre, f) {
            Some(row) => {
                sums.add(cp.joint, &row);
                row.rho
            }
            None => 0.0,
        }
    }

    /// The constraint of model point `cp` on image ray `line` seen from `centre` with focal
    /// length `f` (pixels); `None` behind the camera.
    pub(crate) fn row(
        &self,
        cp: &ContourPoint,
        line: &PluckerLine,
        centre: DVec3,
        f: f64,
    ) -> Option<Row> {
        let x = cp.world;
        let nvec = line.direction;
        let depth = (x - centre).dot(nvec);
        if depth <= 1e-3 {
            return None;
        }
        let scale = f / depth;
        let mut r = line.residual(x) * scale;
        // A = s·[(X nᵀ − (X·n) I) | −[n]×]: the residual's derivative by a world twist (ω, c).
        let xn = x.dot(nvec);
        let mut a = [[0.0f64; 6]; 3];
        let skew = crate::geometry::twist::skew(nvec);
        for (row, a_row) in a.iter_mut().enumerate() {
            for col in 0..3 {
                let id = if row == col { xn } else { 0.0 };
                a_row[col] = scale * (x[row] * nvec[col] - id);
                a_row[3 + col] = -scale * skew.col(col)[row];
            }
        }
        // The residual's direction a move of the point along the outline's normal takes (the
        // rim's surface normal is perpendicular to the ray): the rest, along the outline, is
        // weighed by `tangential_weight`, in the residual and its derivative alike.
        let tau = self.settings.tangential_weight;
        if let Some(u) = (tau < 1.0)
            .then(|| cp.outward.cross(nvec).try_normalize())
            .flatten()
        {
            let weigh = |v: DVec3| {
                let along = u * u.dot(v);
                along + (v - along) * tau
            };
            r = weigh(r);
            for col in 0..6 {
                let c = weigh(DVec3::new(a[0][col], a[1][col], a[2][col]));
                for (row, a_row) in a.iter_mut().enumerate() {
                    a_row[col] = c[row];
                }
            }
        }
        let norm = r.length();
        let k = self.settings.huber_px;
        let (weight, rho) = if norm <= k {
            (1.0, norm * norm)
        } else {
            (k / norm, 2.0 * k * norm - k * k)
        };
        let (weight, rho) = if cp.interior {
            let w = self.settings.interior_weight;
            (weight * w, rho * w)
        } else {
            (weight, rho)
        };
        Some(Row { r, weight, rho, a })
    }

    fn cell_of(&self, p: glam::DVec2) -> Option<(usize, usize)> {
        if p.x < 0.0 || p.y < 0.0 {
            return None;
        }
        let (cx, cy) = (p.x as usize / GRID_CELL_PX, p.y as usize / GRID_CELL_PX);
        (cx < self.grid_width && cy < self.grid_height).then_some((cx, cy))
    }

    /// Links the outline's contour points into the grid (interior points are not on the
    /// silhouette's outline, so no image outline sample may pull them).
    fn fill_grid(&self, grid: &mut Grid, contour: &[ContourPoint]) {
        for (k, cp) in contour.iter().enumerate() {
            if cp.interior {
                continue;
            }
            if let Some((cx, cy)) = self.cell_of(cp.pixel) {
                let cell = cy * self.grid_width + cx;
                grid.next[k] = grid.head[cell];
                grid.head[cell] = k as u16;
            }
        }
    }

    fn clear_grid(&self, grid: &mut Grid, contour: &[ContourPoint]) {
        for cp in contour {
            if let Some((cx, cy)) = self.cell_of(cp.pixel) {
                grid.head[cy * self.grid_width + cx] = u16::MAX;
            }
        }
    }

    /// The contour point nearest `p` (within the gate, normal agreeing). The grid is searched
    /// in square rings of cells around `p`'s cell, nearest first, and stops at the first ring
    /// that cannot hold anything nearer than the best so far; cells are skipped the same way.
    /// The answer is the same as a scan of every cell within the gate, at a fraction of the
    /// cost, because the nearest point is usually a few pixels away.
    fn nearest_model_point(
        &self,
        grid: &Grid,
        contour: &[ContourPoint],
        p: glam::DVec2,
        normal: glam::DVec2,
        gate2: f64,
        accept: impl Fn(&ContourPoint) -> bool,
    ) -> Option<usize> {
        let (cx, cy) = self.cell_of(p)?;
        let cell = GRID_CELL_PX as f64;
        let reach = (self.settings.gate_px / cell).ceil() as usize;
        let mut best = None;
        let mut best_d2 = gate2;
        let mut visit = |gx: usize, gy: usize, best_d2: &mut f64| {
            // Nearest point of the cell's square to p: nothing inside it can be nearer.
            let dx = (gx as f64 * cell - p.x)
                .max(p.x - (gx + 1) as f64 * cell)
                .max(0.0);
            let dy = (gy as f64 * cell - p.y)
                .max(p.y - (gy + 1) as f64 * cell)
                .max(0.0);
            if dx * dx + dy * dy >= *best_d2 {
                return;
            }
            let mut k = grid.head[gy * self.grid_width + gx];
            while k != u16::MAX {
                let cp = &contour[k as usize];
                let d2 = (cp.pixel - p).length_squared();
                if d2 < *best_d2
                    && cp.normal.dot(normal) >= self.settings.min_normal_cos
                    && accept(cp)
                {
                    *best_d2 = d2;
                    best = Some(k as usize);
                }
                k = grid.next[k as usize];
            }
        };
        for r in 0..=reach {
            if r > 0 {
                // Every cell of ring r lies outside the square of rings 0..r−1.
                let inner = (r - 1) as f64 * cell;
                let lo = (p.x - cx as f64 * cell).min((cx + 1) as f64 * cell - p.x);
                let lo = lo
                    .min(p.y - cy as f64 * cell)
                    .min((cy + 1) as f64 * cell - p.y);
                let bound = lo + inner;
                if bound * bound >= best_d2 {
                    break;
                }
            }
            let (x0, x1) = (cx.saturating_sub(r), (cx + r).min(self.grid_width - 1));
            let (y0, y1) = (cy.saturating_sub(r), (cy + r).min(self.grid_height - 1));
            for gy in y0..=y1 {
                let edge_row = gy + r == cy || gy == cy + r;
                if edge_row {
                    for gx in x0..=x1 {
                        visit(gx, gy, &mut best_d2);
                    }
                } else {
                    if cx >= r {
                        visit(cx - r, gy, &mut best_d2);
                    }
                    if r > 0 && cx + r < self.grid_width {
                        visit(cx + r, gy, &mut best_d2);
                    }
                }
            }
        }
        best
    }
}

/// The rotation from `a` to `b` as an angle, radians (for reports and tests).
pub fn rotation_angle_between(a: DVec3, b: DVec3) -> f64 {
    let q: DQuat = rotvec_to_quat(a).inverse() * rotvec_to_quat(b);
    2.0 * q.w.abs().min(1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;
    use proptest::prelude::*;

    /// Every contour point on the grid (the image) within the gate whose normal agrees,
    /// scanned one by one.
    fn brute_force(
        lin: &Linearisation,
        contour: &[ContourPoint],
        p: DVec2,
        normal: DVec2,
        gate2: f64,
    ) -> Option<f64> {
        contour
            .iter()
            .filter(|cp| lin.cell_of(cp.pixel).is_some())
            .filter(|cp| cp.normal.dot(normal) >= lin.settings.min_normal_cos)
            .map(|cp| (cp.pixel - p).length_squared())
            .filter(|&d2| d2 < gate2)
            .min_by(f64::total_cmp)
    }

    #[test]
    fn fewer_views_than_the_full_damping_views_get_their_share_of_the_damping() {
        let tracking = IcpSettings::tracking(8);
        let shares: Vec<f64> = (0..=8).map(|n| tracking.damping_share(n)).collect();
        assert_eq!(shares, [0.25, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0, 1.0, 1.0]);
        let init = IcpSettings::initialisation();
        assert!((0..=8).all(|n| init.damping_share(n) == 1.0));
    }

    proptest! {
        /// The ring search finds a point exactly as near as the nearest of a full scan, and
        /// nothing when the scan finds nothing.
        #[test]
        fn ring_search_finds_the_nearest_contour_point(
            points in prop::collection::vec((-5.0f64..330.0, -5.0f64..250.0, 0.0f64..6.3), 1..300),
            queries in prop::collection::vec((0.0f64..320.0, 0.0f64..240.0, 0.0f64..6.3), 1..40),
        ) {
            let model = nominal_humanoid_for_tests();
            let mut icp = Icp::new(&model, 1, 320, 240, IcpSettings::default());
            let contour: Vec<ContourPoint> = points
                .iter()
                .map(|&(x, y, a)| ContourPoint {
                    world: DVec3::ZERO,
                    pixel: DVec2::new(x, y),
                    normal: DVec2::from_angle(a),
                    joint: 0,
                    shape: 0,
                    outward: DVec3::ZERO,
                    interior: false,
                })
                .collect();
            let gate2 = icp.lin.settings.gate_px.powi(2);
            let grid = &mut icp.lanes[0].grid;
            icp.lin.fill_grid(grid, &contour);
            for &(x, y, a) in &queries {
                let (p, n) = (DVec2::new(x, y), DVec2::from_angle(a));
                let found = icp.lin.nearest_model_point(grid, &contour, p, n, gate2, |_| true);
                let expected = brute_force(&icp.lin, &contour, p, n, gate2);
                let found_d2 = found.map(|k| (contour[k].pixel - p).length_squared());
                prop_assert_eq!(found_d2, expected);
            }
            icp.lin.clear_grid(grid, &contour);
            prop_assert!(grid.head.iter().all(|&h| h == u16::MAX));
        }
    }

    /// A rim point's residual keeps its part across the outline and weighs its part along
    /// it by `tangential_weight`; the derivative is the weighed residual's, as finite
    /// differences of a translated point show.
    #[test]
    fn the_residual_along_the_outline_is_weighed_and_its_derivative_follows() {
        let model = nominal_humanoid_for_tests();
        let settings = |tangential_weight| IcpSettings {
            tangential_weight,
            ..IcpSettings::default()
        };
        let (full, half) = (
            Icp::new(&model, 1, 320, 240, settings(1.0)),
            Icp::new(&model, 1, 320, 240, settings(0.5)),
        );
        // A camera at the origin looking along +z; the image ray through (0, 0, 4); a rim
        // point 3 mm across the outline (outward +x) and 4 mm along it (+y).
        let line = PluckerLine::from_point_direction(DVec3::ZERO, DVec3::Z).unwrap();
        let point = |world| ContourPoint {
            world,
            pixel: DVec2::ZERO,
            normal: DVec2::X,
            joint: 0,
            shape: 0,
            outward: DVec3::X,
            interior: false,
        };
        let x = DVec3::new(0.003, 0.004, 4.0);
        let (f, centre) = (500.0, DVec3::ZERO);
        let a = full.lin.row(&point(x), &line, centre, f).unwrap();
        let b = half.lin.row(&point(x), &line, centre, f).unwrap();
        // 1 mm at 4 m is 0.125 px: 3 mm across gives 0.375 px, 4 mm along 0.5 px.
        let across = |r: DVec3| DVec3::Y.dot(r).abs();
        let along = |r: DVec3| DVec3::X.dot(r).abs();
        assert!((across(a.r) - 0.375).abs() < 1e-9 && (along(a.r) - 0.5).abs() < 1e-9);
        assert!((across(b.r) - 0.375).abs() < 1e-9 && (along(b.r) - 0.25).abs() < 1e-9);
        // The translation columns against finite differences of the weighed residual, across
        // the ray (along it the depth's scale changes, which the linearisation holds fixed).
        let h = 1e-7;
        for axis in 0..2 {
            let moved = half
                .lin
                .row(&point(x + DVec3::AXES[axis] * h), &line, centre, f);
            let numeric = (moved.unwrap().r - b.r) / h;
            let analytic = DVec3::new(b.a[0][3 + axis], b.a[1][3 + axis], b.a[2][3 + axis]);
            assert!(
                (numeric - analytic).length() < 1e-3 * analytic.length().max(1.0),
                "axis {axis}: {numeric} against {analytic}"
            );
        }
    }

    fn nominal_humanoid_for_tests() -> BodyModel {
        crate::body::nominal_humanoid().expect("the nominal humanoid builds")
    }
}
