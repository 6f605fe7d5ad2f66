//! Automatic initialisation: where the subject stands from the silhouettes (rays through each
//! view's silhouette centroid, intersected in the least-squares sense), then a small search over
//! candidate poses (headings × the rest pose, phases of the built-in walk and a few unusual
//! stances: arms raised, leaning, crouching, a leg raised, arms crossed) scored by silhouette
//! overlap and the skin explained ([`FitScore`]), then ICP from the best, a round of its
//! variants (elbows, swaps, arm stances, turned round), ICP from the next best few, and a second
//! round of the winner's variants. The same path re-initialises a lost track.
//!
//! The work is spread over frame sets ([`Initialiser::step`]) with at most
//! [`ITERATIONS_PER_SET`] ICP iterations' worth a set: the search, in the first set, takes
//! [`SEARCH_SCORING_ITERATIONS`] of them and the first refinement the rest; then the
//! refinements and the variants (a refinement that does not finish goes on in the next set,
//! on its views; scoring a round of variants takes [`VARIANT_SCORING_ITERATIONS`], scoring
//! the search's best candidates again on newer views before the later refinements
//! [`RESCORING_ITERATIONS`]), plus
//! [`REFRESH_ITERATIONS`] to refit the best pose so far before a comparison: the person moves
//! meanwhile, and candidates are always compared on the same images. A successful
//! initialisation takes [`INIT_FRAME_SETS`] frame sets; each but the last reports the best
//! pose so far, fitted to its views, as a provisional one ([`InitStep::Provisional`]): a pose
//! from the frame set the subject appears in, flagged as unsettled, rather than none until
//! every alternative is compared.

use super::evidence::{usable_views, ViewAgreement, ViewEvidence};
use super::icp::{Icp, IcpSettings};
use super::recovery::{
    candidate_pose, folded, swap_sides, Candidate, CANDIDATES, MIN_VIEWS, UNFOLDED_TIE,
};
use crate::body::{BodyModel, PlacedShape, Pose, ShapeKind, Skeleton};
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use crate::motion::clip::heading;
use crate::motion::gait::{generate, GaitParams};
use glam::{DMat3, DQuat, DVec3};

/// Headings tried, evenly spaced over the full turn.
const HEADINGS: usize = 12;
/// Phases of each gait cycle tried (besides the rest pose).
const GAIT_PHASES: usize = 6;
/// Elbow flexion the walk phases among the base poses have at least, radians: the forearms
/// held forwards, as a jogger's or a runner's. From there ICP straightens a walker's arm; from a
/// walk's nearly straight arm it does not bend a forearm held in front of the torso, but turns
/// the upper arm about its own axis until the forearm points the wrong way (the jog's first
/// poses 55–65 mm off; 1.0–1.4 did about alike on sim-4cam, 1.6 cost walks: BENCHMARKS.md,
/// session 23).
const WALK_BASE_ELBOW: f64 = 1.2;
/// Unusual stances among the base poses (see [`unusual_stances`]), with the mirror images of
/// the asymmetric ones (leaning, a leg raised, arms crossed).
const STANCES: usize = 9;
/// Candidates refined by ICP after the overlap search.
const REFINED: usize = 3;
/// ICP iterations per refined candidate.
const INIT_ITERATIONS: u32 = 20;
/// Elbow flexions tried on the winning candidate, radians (nearly straight, bent).
pub(crate) const ELBOW_TRIALS: [f64; 2] = [0.3, 1.6];
/// ICP iterations refitting each of the two turned-round poses the heading check compares
/// ([`Initialiser::turned_around`]).
const TURN_ITERATIONS: u32 = 12;
/// ICP iterations per refined variant of the winner.
const VARIANT_ITERATIONS: u32 = 11;
/// Variants refined (of those [`Initialiser::score_variants`] scores) in each round, the best
/// of each of that many kinds. The first round's are the first refinement's variants, refined
/// before the other candidates so that the provisional poses get their arms right early (an
/// arm raised in a cartwheel's start, a runner's elbow: BENCHMARKS.md, session 26); the
/// second round's are the winner's, of that round and the other candidates. The first round's
/// include the body turned round, the second's not (its iterations would make the
/// initialisation a frame set longer).
const VARIANTS_REFINED: [usize; 2] = [VARIANT_KINDS, VARIANT_KINDS - 1];
/// Kinds of variant (elbows, swapped, arm stances, turned round): the best of each is refined.
/// Turned round is a kind of its own: silhouettes barely tell front from back, so before
/// refinement a turned variant scores about as well as a swapped one and lost the one place
/// among them (on the vivid loopback's 2-camera recording the track then faced backwards). With
/// fewer than [`MIN_VIEWS`] usable views it is not tried at all: two views cannot tell the
/// turned pose from the other after refinement either (the loopback's held first frame set was
/// fitted facing backwards), and the tracker's heading check settles it by the way the subject
/// walks.
const VARIANT_KINDS: usize = 4;
/// Shoulder rotations (the right arm's; the left's mirrored) the arm variants try: hanging,
/// raised overhead, out to the side, forwards, across the body.
pub(crate) const ARM_STANCES: [[f64; 3]; 5] = [
    [0.0, 0.0, 0.0],
    [-2.6, 0.0, 0.0],
    [-1.57, 0.0, 0.0],
    [0.0, 0.0, 1.4],
    [0.5, 0.0, 1.0],
];
/// Angle between the body's forward direction and its travel over which it is taken to face
/// backwards, degrees ([`faces_against`]).
pub(crate) const FACING_AGAINST_DEG: f64 = 135.0;
/// How far the subject must have gone since the search for the refinements' candidates
/// still to come that face against it to be refined last, metres: a frame set sees a jogger
/// go 3.5–5 cm at 60 fps, a walker 2–3; a crouch held still moves the centroids 5–15 mm
/// ([`CENTROID_JITTER_M`]).
const INIT_MIN_TRAVEL_M: f64 = 0.03;
/// Pixel step of the search's final scores (of the best [`SEARCH_RESCORED`] of its first
/// pass): coarse enough that the search fits in the first frame set with room left for the
/// first refinement (at a step of 4 the search took two frame sets, which reported no pose;
/// a step of 8 ranked the candidates worse: on sim-4cam jog runs pck50 0.93–1.0 against 1.0
/// at 6, BENCHMARKS.md, session 25).
const SEARCH_STEP: usize = 6;
/// Pixel step of the search's first pass over every base pose at every heading; the best
/// [`SEARCH_RESCORED`] of it are scored again at [`SEARCH_STEP`] (the search's set 12.7–14.4
/// ms on sim-4cam against 18.6–19.3 with every pose at [`SEARCH_STEP`], in a noisy sitting:
/// BENCHMARKS.md, session 25).
const SEARCH_COARSE_STEP: usize = 12;
/// Candidates of the search's first pass scored again at [`SEARCH_STEP`].
const SEARCH_RESCORED: usize = 24;
/// Pixel step of the scores of a winner's variants.
const VARIANT_STEP: usize = 4;
/// Pixel step of the overlap scores that compare refined poses.
const SCORE_STEP: usize = 2;
/// Overlap scores this fine or finer are split across the views on two threads (coarser
/// ones are too short to gain from it; batches of them are split by pose instead).
const FINE_STEP: usize = 2;
/// How far the silhouettes' centroid moves from one frame set to the next with the
/// segmentation alone, metres (5–15 mm for a crouch held still on sim-4cam): a move about this
/// size is mostly that, and the initialisation's carried poses follow little of it.
const CENTROID_JITTER_M: f64 = 0.01;
/// ICP iterations refitting the best pose so far to a new frame set's views.
pub const REFRESH_ITERATIONS: u32 = 4;
/// ICP iterations of the refinements and the variants per frame set.
pub const ITERATIONS_PER_SET: u32 = 24;
/// The share of [`ITERATIONS_PER_SET`] the scoring of a winner's variants takes (38 poses'
/// overlap at `VARIANT_STEP`: 3.6 ms against 0.48 ms an iteration on `sim-4cam`), so that a
/// set that scores them costs what another does. It is not split: it waits for a set with
/// room for it.
pub const VARIANT_SCORING_ITERATIONS: u32 = 8;
/// The share of [`ITERATIONS_PER_SET`] the search takes (every base pose at every heading,
/// 192 poses' overlap at `SEARCH_COARSE_STEP`, the best `SEARCH_RESCORED` again at
/// `SEARCH_STEP`); the first refinement gets the rest of the set.
pub const SEARCH_SCORING_ITERATIONS: u32 = 16;
/// What the search's best `SEARCH_RESCORED` (24) scored again on newer views, before the
/// refinements after the first round of variants, counts as, in ICP iterations (about 1 ms).
pub const RESCORING_ITERATIONS: u32 = 2;
/// Base poses of the search: the rest pose, the walk's phases, the unusual stances.
const BASES: usize = 1 + GAIT_PHASES + STANCES;
/// The most poses scored as one batch: the search, or the variants of a winner (the elbow
/// pairs, the swaps, each arm and both in each stance and bend).
const BATCH_CAPACITY: usize = {
    let search = BASES * HEADINGS;
    let elbows = ELBOW_TRIALS.len() * ELBOW_TRIALS.len();
    let variants = elbows + CANDIDATES.len() + 3 * ARM_STANCES.len() * ELBOW_TRIALS.len();
    if search > variants {
        search
    } else {
        variants
    }
};
/// Frame sets a successful initialisation takes (each but the last reports a provisional
/// pose, the last the pose found): [`Initialiser::step`]'s schedule of the search and the
/// refinements' and the variants' iterations at [`ITERATIONS_PER_SET`] a set, less
/// [`SEARCH_SCORING_ITERATIONS`] in the first, [`VARIANT_SCORING_ITERATIONS`] in each set
/// that scores a round of variants and [`RESCORING_ITERATIONS`] in the one that scores the
/// search's candidates again.
pub const INIT_FRAME_SETS: u32 = {
    // The first refinement, its variants, the other refinements, the winner's variants.
    let tasks = [1, VARIANTS_REFINED[0], REFINED - 1, VARIANTS_REFINED[1]];
    let iterations = [
        INIT_ITERATIONS,
        VARIANT_ITERATIONS,
        INIT_ITERATIONS,
        VARIANT_ITERATIONS,
    ];
    let scoring = [
        0,
        VARIANT_SCORING_ITERATIONS,
        RESCORING_ITERATIONS,
        VARIANT_SCORING_ITERATIONS,
    ];
    // The first refinement starts in the search's set.
    let mut sets = 1;
    let mut budget = ITERATIONS_PER_SET - SEARCH_SCORING_ITERATIONS;
    let mut stage = 0;
    while stage < tasks.len() {
        // A round of variants starts with their scoring, the later refinements with the
        // candidates' rescoring, in a set with room for it.
        if scoring[stage] > 0 {
            if budget < scoring[stage] {
                sets += 1;
                budget = ITERATIONS_PER_SET;
            }
            budget -= scoring[stage];
        }
        let mut task = 0;
        while task < tasks[stage] {
            let mut remaining = iterations[stage];
            while remaining > 0 {
                if budget == 0 {
                    sets += 1;
                    budget = ITERATIONS_PER_SET;
                }
                let n = if remaining < budget {
                    remaining
                } else {
                    budget
                };
                remaining -= n;
                budget -= n;
            }
            task += 1;
        }
        stage += 1;
    }
    sets
};

/// Weight of the skin explained in [`FitScore::total`]. Candidates whose silhouettes barely
/// differ (a forearm in front of the torso, straight or bent) differ in the skin they put
/// where the views see skin; the overlap still leads (weights 0.05–0.15 did about alike on
/// sim-4cam runs, 0.25 let the skin overrule the silhouettes: BENCHMARKS.md, session 22).
pub const SKIN_WEIGHT: f64 = 0.1;

/// How well a pose agrees with the views: what the initialisation and the recovery compare
/// candidates by.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FitScore {
    /// Mean silhouette overlap over the usable views, intersection over union in [0, 1].
    pub overlap: f64,
    /// The share of the skin outline samples seen inside the silhouettes (all usable views)
    /// that the model's skin parts explain, [0, 1]; 0 when the views show no skin (grey
    /// cameras, long sleeves).
    pub skin: f64,
}

impl FitScore {
    /// The overlap plus [`SKIN_WEIGHT`] × the skin explained.
    pub fn total(&self) -> f64 {
        self.overlap + SKIN_WEIGHT * self.skin
    }
}

/// One piece of refinement work: a candidate refined for some iterations, then scored.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Task {
    /// The pose being refined.
    pose: Pose,
    /// Iterations still to run.
    remaining: u32,
}

/// Where a spread-out initialisation is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    /// Nothing under way: the next step searches.
    Idle,
    /// Refining the `k`-th best candidate of the search.
    Refine { k: usize, task: Task },
    /// The best pose's variants of round `round` (0: after the first refinement, 1: after
    /// the last) to be scored: in the set whose task ended, if its budget has room, else at
    /// the start of the next.
    Score { round: usize },
    /// Refining the best pose's `t`-th best variant, in variant round `round`.
    Variant { round: usize, t: usize, task: Task },
    /// The search's best candidates after the first to be scored again on this frame set's
    /// views before the next refinement: the subject has moved on since the search (a
    /// runner's legs are in another phase), and a candidate ranked on the search's views
    /// may no longer be the one that fits.
    Rescore,
}

/// What one [`Initialiser::step`] came to.
#[derive(Debug, Clone, Copy, PartialEq)]
// A pose inline, not boxed: boxing would allocate in the real-time loop.
#[allow(clippy::large_enum_variant)]
pub enum InitStep {
    /// More frame sets are needed.
    Working,
    /// More frame sets are needed, and this is the best pose so far, fitted to this frame
    /// set's views, with its silhouette overlap: a provisional answer (DEGRADED) while the
    /// initialisation still compares alternatives.
    Provisional(Pose, f64),
    /// The initialisation's pose and its silhouette overlap.
    Found(Pose, f64),
    /// The subject cannot be located in these views (the next step starts again).
    Failed,
}

/// The candidate poses of the search (root at the origin, heading zero) and scratch space.
pub struct Initialiser {
    bases: Vec<Pose>,
    /// The body centroid relative to the root for each base pose, metres.
    centroid_offsets: Vec<DVec3>,
    shapes: Vec<PlacedShape>,
    /// The second thread's shapes while a batch of poses is scored on two ([`score_batch`]).
    shapes_b: Vec<PlacedShape>,
    /// A batch of poses to score and their scores (capacity for the largest batch).
    batch: Vec<Pose>,
    batch_scores: Vec<f64>,
    /// Whether batches are scored on two threads (two or more cores).
    parallel: bool,
    scores: Vec<(f64, usize, usize)>,
    /// Pose indices of the right and left elbow flexions (when the model has them).
    elbows: Option<[usize; 2]>,
    stage: Stage,
    /// Scratch for the variants' scores, and the best variants to refine.
    variant_scores: Vec<(f64, usize, Pose)>,
    top: Vec<Pose>,
    /// The best pose so far of the initialisation under way, its score, and whether that
    /// was scored on this frame set's views.
    best: Option<(Pose, FitScore)>,
    best_fresh: bool,
    /// ICP iterations run in the current frame set's step.
    iterations: u32,
    /// Where the subject's silhouettes put it in the last step's views (their centroids'
    /// rays intersected), metres: the poses carried into the next frame set move with it.
    last_centre: Option<DVec3>,
    /// Where the silhouettes put the subject in the search's frame set, metres: the
    /// refinements' candidates still to come face the way it has gone since
    /// ([`faces_against`]).
    search_centre: Option<DVec3>,
    /// Whether the initialisation under way (or the last) refined its winner turned round
    /// against it ([`compared_both_facings`](Self::compared_both_facings)).
    compared_facings: bool,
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

/// What a score counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Terms {
    /// The silhouette overlap alone (the skin share left 0).
    Overlap,
    /// The overlap and the skin explained.
    OverlapAndSkin,
}

/// How well `pose` agrees with the usable `views` (see [`FitScore`]; the `terms` counted),
/// its shapes placed in `shapes`; the views' halves on two threads when `parallel`.
fn fit_score(
    model: &BodyModel,
    views: &[ViewEvidence],
    pose: &Pose,
    step: usize,
    shapes: &mut Vec<PlacedShape>,
    terms: Terms,
    parallel: bool,
) -> FitScore {
    model.place_shapes(pose, shapes);
    agreement_sum(views, shapes, step, terms, parallel).mean()
}

/// The summed agreement of placed `shapes` with the usable `views`: the views' two halves
/// summed apart and then added, on two threads when `parallel` (the same order either way, so
/// the same sum to the bit).
fn agreement_sum(
    views: &[ViewEvidence],
    shapes: &[PlacedShape],
    step: usize,
    terms: Terms,
    parallel: bool,
) -> AgreementSum {
    let half = |views: &[ViewEvidence]| {
        let mut sum = AgreementSum::default();
        for v in views.iter().filter(|v| v.usable) {
            let a = match terms {
                Terms::OverlapAndSkin => v.agreement(shapes, step),
                Terms::Overlap => ViewAgreement {
                    overlap: v.overlap(shapes, step),
                    ..ViewAgreement::default()
                },
            };
            sum.overlap += a.overlap;
            sum.views += 1;
            sum.skin_explained += a.skin_explained;
            sum.skin_samples += a.skin_samples;
        }
        sum
    };
    let (a, b) = views.split_at(views.len() / 2);
    let (a, b) = if parallel && views.len() >= 2 {
        rayon::join(|| half(a), || half(b))
    } else {
        (half(a), half(b))
    };
    AgreementSum {
        overlap: a.overlap + b.overlap,
        views: a.views + b.views,
        skin_explained: a.skin_explained + b.skin_explained,
        skin_samples: a.skin_samples + b.skin_samples,
    }
}

/// Per-view agreements summed over views.
#[derive(Debug, Clone, Copy, Default)]
struct AgreementSum {
    overlap: f64,
    views: usize,
    skin_explained: u32,
    skin_samples: u32,
}

impl AgreementSum {
    /// The mean overlap and the share of skin explained over all views (0 for none).
    fn mean(self) -> FitScore {
        FitScore {
            overlap: if self.views == 0 {
                0.0
            } else {
                self.overlap / self.views as f64
            },
            skin: if self.skin_samples == 0 {
                0.0
            } else {
                f64::from(self.skin_explained) / f64::from(self.skin_samples)
            },
        }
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
        // Phases of a walk, the elbows bent (`WALK_BASE_ELBOW`). (Jog phases were tried as
        // well: their wide stride won the overlap search on the cartwheel's wide first stance
        // facing backwards. With the bent elbows the vivid loopback's 2-camera recording was
        // first initialised facing backwards, until its views were kept from choosing a turned
        // variant: session 24.)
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
                let elbows = ["right_elbow", "left_elbow"].map(|j| sk.dof_start_of(j));
                for e in elbows.into_iter().flatten() {
                    p.values_mut()[e] = p.values()[e].max(WALK_BASE_ELBOW);
                }
                bases.push(p);
            }
        }
        // Each stance and its mirror image (the other leg raised, leaning the other way) where
        // they differ.
        for stance in unusual_stances(sk) {
            let mirrored = swap_sides(sk, &stance);
            bases.push(stance);
            if mirrored != stance {
                bases.push(mirrored);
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
        Initialiser {
            elbows: sk
                .dof_start_of("right_elbow")
                .zip(sk.dof_start_of("left_elbow"))
                .map(|(r, l)| [r, l]),
            scores: Vec::with_capacity(bases.len() * HEADINGS),
            shapes_b: Vec::with_capacity(model.shapes.len()),
            batch: Vec::with_capacity(BATCH_CAPACITY),
            batch_scores: Vec::with_capacity(BATCH_CAPACITY),
            parallel: std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2),
            bases,
            centroid_offsets,
            shapes,
            stage: Stage::Idle,
            variant_scores: Vec::with_capacity(64),
            top: Vec::with_capacity(VARIANT_KINDS),
            best: None,
            best_fresh: false,
            iterations: 0,
            last_centre: None,
            search_centre: None,
            compared_facings: false,
        }
    }

    /// Follows a change of `model`'s dimensions (actor calibration): the candidates' centroid
    /// offsets are recomputed in place.
    pub fn refresh(&mut self, model: &BodyModel) {
        for (base, offset) in self.bases.iter().zip(self.centroid_offsets.iter_mut()) {
            model.place_shapes(base, &mut self.shapes);
            *offset = body_centroid(&self.shapes);
        }
    }

    /// Base pose `base` turned to heading `h` (of [`HEADINGS`]), its root at the origin.
    fn turned_base(&self, base: usize, h: usize) -> Pose {
        let mut p = self.bases[base];
        p.set_root_rotation(quat_to_rotvec(
            heading_turn(h) * rotvec_to_quat(p.root_rotation()),
        ));
        p
    }

    fn candidate(&self, base: usize, h: usize, centre: DVec3) -> Pose {
        let mut p = self.turned_base(base, h);
        p.set_root_translation(centre - heading_turn(h) * self.centroid_offsets[base]);
        p
    }

    /// Puts the search's candidates from `from` on that face against the way the subject has
    /// gone since the search (at least [`INIT_MIN_TRAVEL_M`] to `centre`) after the others,
    /// each part still best first: silhouettes barely tell front from back. The first
    /// refinement starts in the search's own frame set, before any travel shows
    /// ([`first_refinement_facing_the_travel`](Self::first_refinement_facing_the_travel)
    /// starts it again).
    fn rank_by_travel(&mut self, centre: DVec3, from: usize) {
        let Some(travel) = self
            .search_centre
            .map(|start| (centre - start).with_y(0.0))
            .filter(|t| t.length() >= INIT_MIN_TRAVEL_M)
        else {
            return;
        };
        let mut scores = std::mem::take(&mut self.scores);
        let rest = scores.get_mut(from..).unwrap_or_default();
        // Stable (and in place): each part keeps its order by score.
        sort_by_score_descending(rest, |&(_, base, h)| {
            if faces_against(&self.turned_base(base, h), travel) {
                0.0
            } else {
                1.0
            }
        });
        self.scores = scores;
    }

    /// `pose` turned by half a turn about the vertical through its root (the other answer to
    /// the front/back ambiguity of silhouettes), and turned with the legs swapped (with few
    /// views the legs' front/back order is as ambiguous: a turn alone put the vivid loopback's
    /// knees on the wrong legs), each refitted by 12 ICP iterations (`TURN_ITERATIONS`) with
    /// the initialisation settings; the better by [`FitScore`].
    pub fn turned_around(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
        pose: &Pose,
    ) -> Pose {
        let tracking = *icp.settings();
        icp.set_settings(IcpSettings {
            max_iterations: TURN_ITERATIONS,
            ..IcpSettings::initialisation()
        });
        let [turned, swapped] = [Candidate::TurnAround, Candidate::TurnAroundSwapLegs].map(|c| {
            let mut p = candidate_pose(&model.skeleton, pose, c);
            icp.refine(model, views, &mut p, None);
            (p, self.score(model, views, &p, SCORE_STEP).total())
        });
        icp.set_settings(tracking);
        if swapped.1 > turned.1 {
            swapped.0
        } else {
            turned.0
        }
    }

    /// Mean silhouette overlap of `pose` over the usable views.
    pub fn overlap(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        pose: &Pose,
        step: usize,
    ) -> f64 {
        self.score_of(model, views, pose, step, Terms::Overlap)
            .overlap
    }

    /// How well `pose` agrees with the usable views: overlap and skin ([`FitScore`]).
    pub fn score(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        pose: &Pose,
        step: usize,
    ) -> FitScore {
        self.score_of(model, views, pose, step, Terms::OverlapAndSkin)
    }

    /// [`fit_score`] of one pose counting `terms`.
    fn score_of(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        pose: &Pose,
        step: usize,
        terms: Terms,
    ) -> FitScore {
        // A fine score is a pass over every view's box: the views' halves on two threads.
        let parallel = self.parallel && step <= FINE_STEP;
        fit_score(model, views, pose, step, &mut self.shapes, terms, parallel)
    }

    /// Scores on two threads where that helps (`true`, the default with two or more cores)
    /// or on the calling thread alone; the scores, and so the initialisation, are the same.
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on && std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2);
    }

    /// Scores each pose of `self.batch` by [`score`](Self::score) (its total) into
    /// `self.batch_scores`, the two halves of the batch on two threads when there are two
    /// cores (rayon's join: nothing is spawned, nothing allocates). The scores are the same
    /// either way.
    fn score_batch(&mut self, model: &BodyModel, views: &[ViewEvidence], step: usize) {
        let n = self.batch.len();
        self.batch_scores.clear();
        self.batch_scores.resize(n, 0.0);
        let (poses_a, poses_b) = self.batch.split_at(n / 2);
        let (out_a, out_b) = self.batch_scores.split_at_mut(n / 2);
        let (shapes_a, shapes_b) = (&mut self.shapes, &mut self.shapes_b);
        let score = |poses: &[Pose], out: &mut [f64], shapes: &mut Vec<PlacedShape>| {
            for (p, o) in poses.iter().zip(out) {
                *o = fit_score(model, views, p, step, shapes, Terms::OverlapAndSkin, false).total();
            }
        };
        if self.parallel && n >= 2 {
            rayon::join(
                || score(poses_a, out_a, shapes_a),
                || score(poses_b, out_b, shapes_b),
            );
        } else {
            score(poses_a, out_a, shapes_a);
            score(poses_b, out_b, shapes_b);
        }
    }

    /// Finds a pose from the views alone, all stages at once: returns it with its overlap, or
    /// `None` when the subject cannot be located.
    pub fn initialise(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
    ) -> Option<(Pose, f64)> {
        self.cancel();
        loop {
            match self.step(model, views, icp) {
                InitStep::Working | InitStep::Provisional(..) => continue,
                InitStep::Found(pose, overlap) => return Some((pose, overlap)),
                InitStep::Failed => return None,
            }
        }
    }

    /// Forgets an initialisation under way (the next step starts with the search).
    pub fn cancel(&mut self) {
        self.stage = Stage::Idle;
        self.best = None;
        self.last_centre = None;
    }

    /// Whether the last initialisation refined its winner turned round too and kept the
    /// better by score: with fewer than three usable views it does not (two views cannot tell
    /// the turned pose from the other), and the facing it found is a guess until the
    /// subject's travel settles it.
    pub fn compared_both_facings(&self) -> bool {
        self.compared_facings
    }

    /// True while an initialisation is under way.
    pub fn in_progress(&self) -> bool {
        self.stage != Stage::Idle
    }

    /// One frame set's share of the initialisation on `views` (see the module's notes).
    pub fn step(&mut self, model: &BodyModel, views: &[ViewEvidence], icp: &mut Icp) -> InitStep {
        let Some(centre) = triangulate_centroids(views) else {
            self.cancel();
            return InitStep::Failed;
        };
        let tracking = *icp.settings();
        self.iterations = 0;
        self.follow_subject(centre);
        let mut result = self.stage_step(model, views, icp, centre);
        if result == InitStep::Working {
            if let Some((pose, overlap)) = self.provisional(model, views, icp) {
                result = InitStep::Provisional(pose, overlap);
            }
        }
        icp.set_settings(tracking);
        result
    }

    /// Moves the poses carried over from the last frame set (the refinement under way, the
    /// variants waiting for theirs and the best so far) by the subject's move since: `centre`
    /// against the last one, shrunk where it is within the centroid's own jitter
    /// ([`CENTROID_JITTER_M`]). A jogger covers 5 cm a frame set at 60 fps, and the few
    /// iterations a carried pose gets on new views would spend themselves catching up.
    fn follow_subject(&mut self, centre: DVec3) {
        let last = self.last_centre.replace(centre);
        let Some(step) = last.map(|l| centre - l).filter(|m| m.is_finite()) else {
            return;
        };
        if self.stage == Stage::Idle {
            return;
        }
        // No move at all: 1 − ∞, kept as 0.
        let keep = (1.0 - CENTROID_JITTER_M * CENTROID_JITTER_M / step.length_squared()).max(0.0);
        let moved = step * keep;
        let shift = |pose: &mut Pose| pose.set_root_translation(pose.root_translation() + moved);
        match &mut self.stage {
            Stage::Refine { task, .. } | Stage::Variant { task, .. } => shift(&mut task.pose),
            Stage::Idle | Stage::Score { .. } | Stage::Rescore => {}
        }
        if let Some((best, _)) = &mut self.best {
            shift(best);
        }
        self.top.iter_mut().for_each(shift);
    }

    /// The best pose so far on this frame set's views (refitted by [`REFRESH_ITERATIONS`]
    /// if it was scored on older ones), or before there is one, the first refinement's pose
    /// under way (its iterations ran on these views); `None` during the search.
    fn provisional(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
    ) -> Option<(Pose, f64)> {
        if let Some((mut best, score)) = self.best {
            if self.best_fresh {
                return Some((best, score.overlap));
            }
            self.run_icp(model, views, icp, &mut best, REFRESH_ITERATIONS);
            let score = self.score(model, views, &best, SCORE_STEP);
            self.best = Some((best, score));
            self.best_fresh = true;
            return Some((best, score.overlap));
        }
        match self.stage {
            Stage::Refine { k: 0, task } if task.remaining < INIT_ITERATIONS => {
                let score = self.overlap(model, views, &task.pose, SCORE_STEP);
                Some((task.pose, score))
            }
            _ => None,
        }
    }

    fn stage_step(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
        centre: DVec3,
    ) -> InitStep {
        self.best_fresh = false;
        self.first_refinement_facing_the_travel(centre);
        let mut budget = ITERATIONS_PER_SET;
        if self.stage == Stage::Idle {
            if !self.search(model, views, centre) {
                return InitStep::Failed;
            }
            budget -= SEARCH_SCORING_ITERATIONS;
        }
        while budget > 0 {
            let mut task = match self.stage {
                Stage::Refine { task, .. } | Stage::Variant { task, .. } => task,
                Stage::Score { round } => {
                    // The scoring is not split: it waits for a set with room for it.
                    if budget < VARIANT_SCORING_ITERATIONS {
                        return InitStep::Working;
                    }
                    budget -= VARIANT_SCORING_ITERATIONS;
                    self.score_variants(model, views, VARIANTS_REFINED[round]);
                    if let Some(done) = self.start_variant(round, 0) {
                        return done;
                    }
                    continue;
                }
                Stage::Rescore => {
                    if budget < RESCORING_ITERATIONS {
                        return InitStep::Working;
                    }
                    budget -= RESCORING_ITERATIONS;
                    self.rescore(model, views, centre, 1, SEARCH_RESCORED, SEARCH_STEP);
                    self.stage = self.refinement(1, centre);
                    continue;
                }
                Stage::Idle => break,
            };
            let n = task.remaining.min(budget);
            self.run_icp(model, views, icp, &mut task.pose, n);
            budget -= n;
            task.remaining -= n;
            if task.remaining > 0 {
                self.set_task(task);
                return InitStep::Working;
            }
            self.consider(model, views, icp, task.pose);
            if let Some(done) = self.advance_stage(centre) {
                return done;
            }
        }
        InitStep::Working
    }

    /// The search: every base pose at every heading, placed at `centre` (where the
    /// silhouettes put the subject) and scored on `views`, best first; the best becomes the
    /// first refinement. False when there is nothing to refine.
    fn search(&mut self, model: &BodyModel, views: &[ViewEvidence], centre: DVec3) -> bool {
        self.best = None;
        self.search_centre = Some(centre);
        self.compared_facings = false;
        self.scores.clear();
        for base in 0..self.bases.len() {
            for h in 0..HEADINGS {
                self.scores.push((0.0, base, h));
            }
        }
        self.rescore(
            model,
            views,
            centre,
            0,
            self.scores.len(),
            SEARCH_COARSE_STEP,
        );
        // The best of them scored again, finer, and put in that order ahead of the rest.
        self.rescore(model, views, centre, 0, SEARCH_RESCORED, SEARCH_STEP);
        let Some(&(_, base, h)) = self.scores.first() else {
            return false;
        };
        self.stage = Stage::Refine {
            k: 0,
            task: Task {
                pose: self.candidate(base, h, centre),
                remaining: INIT_ITERATIONS,
            },
        };
        true
    }

    /// Scores `n` of the search's candidates from the `from`-th, placed at `centre`, on
    /// `views` at pixel step `step` and puts them in order, best first (the others stay where
    /// they are).
    fn rescore(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        centre: DVec3,
        from: usize,
        n: usize,
        step: usize,
    ) {
        let from = from.min(self.scores.len());
        let to = (from + n).min(self.scores.len());
        self.batch.clear();
        for &(_, base, h) in &self.scores[from..to] {
            let p = self.candidate(base, h, centre);
            self.batch.push(p);
        }
        self.score_batch(model, views, step);
        for (s, &score) in self.scores[from..to].iter_mut().zip(&self.batch_scores) {
            s.0 = score;
        }
        sort_by_score_descending(&mut self.scores[from..to], |s| s.0);
    }

    /// The first refinement, begun in the search's own frame set before the subject's travel
    /// could show, started again from the best candidate that does not face against the
    /// travel once it shows (see [`rank_by_travel`](Self::rank_by_travel)), with the
    /// iterations it had left (the schedule holds): silhouettes barely tell front from back,
    /// the way the subject moves does.
    fn first_refinement_facing_the_travel(&mut self, centre: DVec3) {
        let Stage::Refine { k: 0, task } = self.stage else {
            return;
        };
        let Some(&(_, base, h)) = self.scores.first() else {
            return;
        };
        self.rank_by_travel(centre, 0);
        if let Some(&(_, b, t)) = self.scores.first().filter(|s| (s.1, s.2) != (base, h)) {
            self.stage = Stage::Refine {
                k: 0,
                task: Task {
                    pose: self.candidate(b, t, centre),
                    remaining: task.remaining,
                },
            };
        }
    }

    /// Puts `task` back into the current stage.
    fn set_task(&mut self, task: Task) {
        match &mut self.stage {
            Stage::Refine { task: t, .. } | Stage::Variant { task: t, .. } => *t = task,
            Stage::Idle | Stage::Score { .. } | Stage::Rescore => {}
        }
    }

    /// Moves on after a finished task: the first refinement's variants, the next candidate,
    /// the winner's variants, the next variant, or the end (returned).
    fn advance_stage(&mut self, centre: DVec3) -> Option<InitStep> {
        let refined = REFINED.min(self.scores.len());
        self.stage = match self.stage {
            Stage::Refine { k: 0, .. } => Stage::Score { round: 0 },
            Stage::Refine { k, .. } if k + 1 < refined => self.refinement(k + 1, centre),
            Stage::Variant { round, t, .. } if t + 1 < self.top.len() => {
                return self.start_variant(round, t + 1);
            }
            Stage::Variant { round: 0, .. } if refined > 1 => Stage::Rescore,
            // A second round from the winner: one variant may fix the heading, the next an
            // arm.
            Stage::Refine { .. } | Stage::Variant { round: 0, .. } => Stage::Score { round: 1 },
            Stage::Variant { .. } | Stage::Idle | Stage::Score { .. } | Stage::Rescore => {
                return Some(self.finish());
            }
        };
        None
    }

    /// The refinement of the search's `k`-th candidate (ranked by the travel first).
    fn refinement(&mut self, k: usize, centre: DVec3) -> Stage {
        self.rank_by_travel(centre, k);
        let (_, base, h) = self.scores[k];
        Stage::Refine {
            k,
            task: Task {
                pose: self.candidate(base, h, centre),
                remaining: INIT_ITERATIONS,
            },
        }
    }

    /// The refinement of round `round`'s `t`-th variant, or the end (returned) when there is
    /// none.
    fn start_variant(&mut self, round: usize, t: usize) -> Option<InitStep> {
        let Some(&pose) = self.top.get(t) else {
            return Some(self.finish());
        };
        self.stage = Stage::Variant {
            round,
            t,
            task: Task {
                pose,
                remaining: VARIANT_ITERATIONS,
            },
        };
        None
    }

    /// The end of an initialisation: the best pose found, if any.
    fn finish(&mut self) -> InitStep {
        self.stage = Stage::Idle;
        match self.best.take() {
            Some((pose, score)) => InitStep::Found(pose, score.overlap),
            None => InitStep::Failed,
        }
    }

    /// The winner's variants scored (no ICP), the best [`VARIANTS_REFINED`] kept in
    /// `top` for refinement. Silhouettes are ambiguous where the variants differ: an arm held
    /// against the body barely changes them, and ICP does not unfold it (the elbows straight
    /// and bent); they barely tell left from right and front from back (the legs and arms
    /// swapped, turned round); and ICP does not swing an arm from the side to overhead in a
    /// few steps (each arm in each of the stances' positions).
    fn score_variants(&mut self, model: &BodyModel, views: &[ViewEvidence], keep: usize) {
        self.top.clear();
        let Some((winner, _)) = self.best else {
            return;
        };
        let sk = &model.skeleton;
        self.variant_scores.clear();
        self.batch.clear();
        // Variants by kind (0: elbows, 1: swapped, 2: arm stances, 3: turned round): the best
        // of each kind is refined, as a small change always scores best before refinement.
        // Collected first, then scored as one batch and the scores filled in.
        let push = |this: &mut Self, kind: usize, pose: Pose| {
            this.variant_scores.push((0.0, kind, pose));
            this.batch.push(pose);
        };
        if let Some(elbows) = self.elbows {
            for right in ELBOW_TRIALS {
                for left in ELBOW_TRIALS {
                    let mut p = winner;
                    p.values_mut()[elbows[0]] = right;
                    p.values_mut()[elbows[1]] = left;
                    push(self, 0, p);
                }
            }
        }
        // Two views barely tell front from back at all: the body turned round is left to the
        // heading check, which goes by the way the subject walks.
        let turns = usable_views(views) >= MIN_VIEWS;
        for c in CANDIDATES {
            let kind = match c {
                Candidate::SwapLegs | Candidate::SwapArms => 1,
                Candidate::TurnAround | Candidate::TurnAroundSwapLegs => 3,
            };
            if kind == 3 && !turns {
                continue;
            }
            push(self, kind, candidate_pose(sk, &winner, c));
        }
        // Each arm alone, and both together, in each stance.
        let (right, left) = (arm_dofs(sk, 0), arm_dofs(sk, 1));
        for arms in [[right, None], [None, left], [right, left]] {
            if arms.iter().all(Option::is_none) {
                continue;
            }
            for stance in ARM_STANCES {
                for bend in ELBOW_TRIALS {
                    let mut p = winner;
                    for (side, dofs) in arms.iter().enumerate() {
                        if let Some(dofs) = *dofs {
                            set_arm(&mut p, dofs, side, stance, bend);
                        }
                    }
                    p.clamp_to_limits(sk);
                    push(self, 2, p);
                }
            }
        }
        self.score_batch(model, views, VARIANT_STEP);
        for (v, &score) in self.variant_scores.iter_mut().zip(&self.batch_scores) {
            v.0 = score;
        }
        sort_by_score_descending(&mut self.variant_scores, |s| s.0);
        for kind in 0..keep.min(VARIANT_KINDS) {
            if let Some(&(_, _, p)) = self.variant_scores.iter().find(|v| v.1 == kind) {
                self.top.push(p);
                self.compared_facings |= kind == 3;
            }
        }
        for &(_, _, p) in self.variant_scores.iter() {
            if self.top.len() >= keep {
                break;
            }
            if !self.top.contains(&p) {
                self.top.push(p);
            }
        }
    }

    /// Scores a refined candidate against the best so far (refitted to these views first if it
    /// was scored on older ones) and keeps the better.
    fn consider(&mut self, model: &BodyModel, views: &[ViewEvidence], icp: &mut Icp, pose: Pose) {
        if let (Some((mut best, _)), false) = (self.best, self.best_fresh) {
            self.run_icp(model, views, icp, &mut best, REFRESH_ITERATIONS);
            let score = self.score(model, views, &best, SCORE_STEP);
            self.best = Some((best, score));
        }
        let score = self.score(model, views, &pose, SCORE_STEP);
        if self.best.as_ref().is_none_or(|(best, best_score)| {
            compared_score(model, &pose, &score) > compared_score(model, best, best_score)
        }) {
            self.best = Some((pose, score));
        }
        self.best_fresh = true;
    }

    /// `iterations` light-damped ICP iterations of `pose` on `views`.
    fn run_icp(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
        pose: &mut Pose,
        iterations: u32,
    ) {
        if iterations == 0 {
            return;
        }
        icp.set_settings(IcpSettings {
            max_iterations: iterations,
            ..IcpSettings::initialisation()
        });
        let report = icp.refine(model, views, pose, None);
        self.iterations += report.iterations;
    }

    /// ICP iterations the last [`step`](Self::step) ran.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }
}

/// What a refined candidate's `score` counts for against the best so far: a pose with an
/// elbow folded flat ([`folded`]) gives up [`UNFOLDED_TIE`], as in the recovery's search. The
/// silhouettes barely tell a folded forearm from a bent one (it hides in the upper arm's
/// outline) and no clip folds an elbow that far; on sim-4cam run seed 9 a candidate with the
/// left elbow at its limit (2.6 rad against 0.9) beat the right one in the initialisation's
/// third frame set and its provisional poses were 60–70 mm off for two more (BENCHMARKS.md,
/// session 27).
fn compared_score(model: &BodyModel, pose: &Pose, score: &FitScore) -> f64 {
    let given_up = if folded(model, pose) {
        UNFOLDED_TIE
    } else {
        0.0
    };
    score.total() - given_up
}

/// The turn about the vertical to heading `h` of [`HEADINGS`].
fn heading_turn(h: usize) -> DQuat {
    DQuat::from_rotation_y(std::f64::consts::TAU * h as f64 / HEADINGS as f64)
}

/// True when `pose` faces more than 135° away from the horizontal part of `travel` (metres):
/// people in a capture volume move forwards, and a cartwheel's sideways travel is left alone.
pub(crate) fn faces_against(pose: &Pose, travel: DVec3) -> bool {
    let forward = (rotvec_to_quat(pose.root_rotation()) * DVec3::X).with_y(0.0);
    match (forward.try_normalize(), travel.with_y(0.0).try_normalize()) {
        (Some(f), Some(t)) => f.dot(t) < FACING_AGAINST_DEG.to_radians().cos(),
        _ => false,
    }
}

/// The (shoulder, elbow) DoF starts of the right (`side` 0) or left arm; `None` when the
/// skeleton lacks them.
pub(crate) fn arm_dofs(sk: &Skeleton, side: usize) -> Option<(usize, usize)> {
    let (shoulder, elbow) = if side == 0 {
        ("right_shoulder", "right_elbow")
    } else {
        ("left_shoulder", "left_elbow")
    };
    Some((sk.dof_start_of(shoulder)?, sk.dof_start_of(elbow)?))
}

/// Puts arm `side` (0: right, 1: left, whose stance is mirrored: (x, y, z) → (−x, −y, z)) of
/// `pose`, its DoF starts `(shoulder, elbow)`, in the right arm's shoulder rotation `stance`
/// with elbow flexion `bend` (radians). Not clamped to the limits.
pub(crate) fn set_arm(
    pose: &mut Pose,
    (shoulder, elbow): (usize, usize),
    side: usize,
    stance: [f64; 3],
    bend: f64,
) {
    let sign = if side == 0 { 1.0 } else { -1.0 };
    let v = pose.values_mut();
    v[shoulder] = sign * stance[0];
    v[shoulder + 1] = sign * stance[1];
    v[shoulder + 2] = stance[2];
    v[elbow] = bend;
}

/// Start poses no walk has (root at the origin, heading zero): arms raised, leaning sideways
/// with arms raised, crouching, the right leg raised, arms crossed, a T pose. Joints the
/// skeleton lacks are skipped.
fn unusual_stances(sk: &Skeleton) -> Vec<Pose> {
    // (joint, rotation vector or hinge angle): the DeepMimic conventions (the body faces +x,
    // its right at +z; a positive z rotation swings a limb forwards; knees flex negative).
    type Setting = (&'static str, [f64; 3]);
    let stances: [&[Setting]; 6] = [
        &[
            ("right_shoulder", [-2.6, 0.0, 0.0]),
            ("left_shoulder", [2.6, 0.0, 0.0]),
            ("right_elbow", [0.2, 0.0, 0.0]),
            ("left_elbow", [0.2, 0.0, 0.0]),
        ],
        &[
            ("root", [0.15, 0.0, 0.0]),
            ("chest", [0.35, 0.0, 0.0]),
            ("right_shoulder", [-2.4, 0.0, 0.0]),
            ("left_shoulder", [2.4, 0.0, 0.0]),
        ],
        &[
            ("chest", [0.0, 0.0, -0.5]),
            ("right_hip", [0.0, 0.0, 1.6]),
            ("left_hip", [0.0, 0.0, 1.6]),
            ("right_knee", [-2.0, 0.0, 0.0]),
            ("left_knee", [-2.0, 0.0, 0.0]),
            ("right_ankle", [0.0, 0.0, 0.4]),
            ("left_ankle", [0.0, 0.0, 0.4]),
            ("right_shoulder", [0.0, 0.0, 1.2]),
            ("left_shoulder", [0.0, 0.0, 1.2]),
        ],
        &[
            ("right_hip", [0.0, 0.0, 1.5]),
            ("right_knee", [-1.6, 0.0, 0.0]),
        ],
        &[
            ("right_shoulder", [0.4, 0.0, 1.2]),
            ("left_shoulder", [-0.4, 0.0, 1.2]),
            ("right_elbow", [1.9, 0.0, 0.0]),
            ("left_elbow", [1.9, 0.0, 0.0]),
        ],
        &[
            ("right_shoulder", [-1.57, 0.0, 0.0]),
            ("left_shoulder", [1.57, 0.0, 0.0]),
        ],
    ];
    stances
        .iter()
        .map(|settings| {
            let mut p = Pose::zero(sk);
            for (name, v) in settings.iter() {
                let Some(j) = sk.joint_index(name) else {
                    continue;
                };
                let joint = &sk.joints()[j];
                let s = joint.dof_start;
                match joint.kind {
                    crate::body::JointKind::Root => {
                        p.values_mut()[s + 3..s + 6].copy_from_slice(v);
                    }
                    crate::body::JointKind::Ball => p.values_mut()[s..s + 3].copy_from_slice(v),
                    crate::body::JointKind::Hinge { .. } => p.values_mut()[s] = v[0],
                    crate::body::JointKind::Fixed => {}
                }
            }
            p.clamp_to_limits(sk);
            p
        })
        .collect()
}

/// Sorts `items` by `score`, highest first, keeping the order of equal scores (and of NaN
/// ones). An insertion sort in place: the standard library's stable sort allocates a buffer
/// for more than a few elements, and this runs in the real-time loop (a re-initialisation).
fn sort_by_score_descending<T: Copy>(items: &mut [T], score: impl Fn(&T) -> f64) {
    for i in 1..items.len() {
        let item = items[i];
        let s = score(&item);
        let mut j = i;
        while j > 0 && score(&items[j - 1]) < s {
            items[j] = items[j - 1];
            j -= 1;
        }
        items[j] = item;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_score_sort_is_descending_and_stable_as_the_standard_one() {
        let scores = [0.5, 0.9, 0.5, 0.1, 0.9, 0.7, 0.5, 0.2, 0.9, 0.0, 0.7, 0.3];
        let mut ours: Vec<(f64, usize)> = scores.iter().copied().zip(0..).collect();
        let mut std_sorted = ours.clone();
        std_sorted.sort_by(|a, b| b.0.total_cmp(&a.0));
        sort_by_score_descending(&mut ours, |x| x.0);
        assert_eq!(ours, std_sorted);
        assert_eq!(ours[..3].iter().map(|x| x.1).collect::<Vec<_>>(), [1, 4, 8]);
    }

    #[test]
    fn carried_poses_follow_the_subject_but_not_the_centroids_jitter() {
        let rig = rig_config::default_rig().unwrap();
        let model = crate::body::humanoid(&rig.subject).unwrap();
        let mut init = Initialiser::new(&model);
        let pose = Pose::zero(&model.skeleton);
        init.stage = Stage::Refine {
            k: 0,
            task: Task { pose, remaining: 5 },
        };
        init.best = Some((
            pose,
            FitScore {
                overlap: 0.8,
                skin: 0.0,
            },
        ));
        init.top.push(pose);
        init.last_centre = Some(DVec3::ZERO);
        let carried = |init: &Initialiser| {
            let Stage::Refine { task, .. } = init.stage else {
                panic!("{:?}", init.stage)
            };
            let best = init.best.unwrap().0.root_translation();
            let top = init.top[0].root_translation();
            assert_eq!(best, task.pose.root_translation());
            assert_eq!(top, best);
            task.pose.root_translation()
        };
        // A jogger's step at 60 fps: followed nearly whole (0.96 of it).
        init.follow_subject(DVec3::new(0.05, 0.0, 0.0));
        let after_step = carried(&init);
        assert!(
            (after_step - DVec3::new(0.048, 0.0, 0.0)).length() < 1e-9,
            "{after_step}"
        );
        // The centroid's jitter of a still subject: not followed.
        init.follow_subject(DVec3::new(0.05, 0.004, -0.003));
        assert_eq!(carried(&init), after_step);
        // A new initialisation starts where the subject is, with nothing to carry.
        init.cancel();
        init.follow_subject(DVec3::new(0.5, 0.0, 0.0));
        assert_eq!(init.last_centre, Some(DVec3::new(0.5, 0.0, 0.0)));
    }

    #[test]
    fn candidates_facing_against_the_travel_are_refined_last_and_only_once_it_shows() {
        let rig = rig_config::default_rig().unwrap();
        let model = crate::body::humanoid(&rig.subject).unwrap();
        let mut init = Initialiser::new(&model);
        // Heading index 0 faces +x, 6 faces −x, 3 a quarter turn: (score, base, heading).
        let ranked = [
            (0.9, 0, 6),
            (0.8, 1, 0),
            (0.7, 2, 6),
            (0.6, 0, 3),
            (0.5, 2, 0),
        ];
        init.scores.extend(ranked);
        init.search_centre = Some(DVec3::ZERO);
        // 2 cm: within what the centroids do by themselves; the order stands.
        init.rank_by_travel(DVec3::new(0.02, 0.0, 0.0), 0);
        assert_eq!(init.scores, ranked);
        // 5 cm along +x (and some height, which does not count): those facing −x go last, in
        // their order; the quarter turn (sideways, as a cartwheel goes) is not against it.
        init.rank_by_travel(DVec3::new(0.05, 0.3, 0.0), 0);
        let order: Vec<_> = init.scores.iter().map(|s| s.0).collect();
        assert_eq!(order, [0.8, 0.6, 0.5, 0.9, 0.7]);
        // From the second on (the first already refined): the first stays where it is.
        init.scores.clear();
        init.scores.extend(ranked);
        init.rank_by_travel(DVec3::new(0.05, 0.0, 0.0), 1);
        let order: Vec<_> = init.scores.iter().map(|s| s.0).collect();
        assert_eq!(order, [0.9, 0.8, 0.6, 0.5, 0.7]);
        // The heading check's rule on poses.
        let mut pose = Pose::zero(&model.skeleton);
        assert!(!faces_against(&pose, DVec3::X));
        assert!(faces_against(&pose, -DVec3::X));
        pose.set_root_rotation(DVec3::new(0.0, 2.0, 0.0));
        assert!(
            !faces_against(&pose, DVec3::X),
            "115° from the travel is not against it"
        );
        pose.set_root_rotation(DVec3::new(0.0, 2.6, 0.0));
        assert!(faces_against(&pose, DVec3::X), "149° is");
        assert!(
            !faces_against(&pose, DVec3::ZERO),
            "no travel, no direction"
        );
    }

    /// The default subject's initialiser as after a search at the origin that ranked
    /// `scores` (score, base, heading), best first.
    fn searched(scores: [(f64, usize, usize); 3]) -> Initialiser {
        let rig = rig_config::default_rig().unwrap();
        let model = crate::body::humanoid(&rig.subject).unwrap();
        let mut init = Initialiser::new(&model);
        init.scores.extend(scores);
        init.search_centre = Some(DVec3::ZERO);
        init
    }

    #[test]
    fn the_first_refinement_s_variants_come_before_the_other_candidates_and_the_winner_s_last() {
        let mut init = searched([(0.9, 1, 0), (0.8, 2, 0), (0.7, 0, 0)]);
        let task = Task {
            pose: init.candidate(1, 0, DVec3::ZERO),
            remaining: 0,
        };
        init.top.extend([task.pose, task.pose]);
        let after = |init: &mut Initialiser, stage: Stage| {
            init.stage = stage;
            let done = init.advance_stage(DVec3::ZERO);
            (done, init.stage)
        };
        let variant = |round, t| Stage::Variant { round, t, task };
        assert_eq!(
            after(&mut init, Stage::Refine { k: 0, task }),
            (None, Stage::Score { round: 0 })
        );
        let next_variant = Stage::Variant {
            round: 0,
            t: 1,
            task: Task {
                remaining: VARIANT_ITERATIONS,
                ..task
            },
        };
        assert_eq!(after(&mut init, variant(0, 0)), (None, next_variant));
        assert_eq!(after(&mut init, variant(0, 1)), (None, Stage::Rescore));
        let second = Stage::Refine {
            k: 2,
            task: Task {
                pose: init.candidate(0, 0, DVec3::ZERO),
                remaining: INIT_ITERATIONS,
            },
        };
        assert_eq!(
            after(&mut init, Stage::Refine { k: 1, task }),
            (None, second)
        );
        assert_eq!(
            after(&mut init, Stage::Refine { k: 2, task }),
            (None, Stage::Score { round: 1 })
        );
        // No best pose in this test: the end finds none.
        assert_eq!(
            after(&mut init, variant(1, 1)),
            (Some(InitStep::Failed), Stage::Idle)
        );
    }

    #[test]
    fn a_first_refinement_facing_against_the_travel_starts_again_from_one_that_does_not() {
        // The search's best faces −x (heading 6), the next +x (heading 0).
        let mut init = searched([(0.9, 1, 6), (0.8, 2, 0), (0.7, 0, 6)]);
        let refining = |init: &Initialiser| match init.stage {
            Stage::Refine { k: 0, task } => task,
            other => panic!("{other:?}"),
        };
        init.stage = Stage::Refine {
            k: 0,
            task: Task {
                pose: init.candidate(1, 6, DVec3::ZERO),
                remaining: 12,
            },
        };
        // No travel yet (the search's own set, or a subject standing still): it goes on.
        init.first_refinement_facing_the_travel(DVec3::new(0.01, 0.0, 0.0));
        assert_eq!(refining(&init).pose, init.candidate(1, 6, DVec3::ZERO));
        // 5 cm along +x: the best candidate facing +x, where the subject is now, with the
        // iterations the first had left.
        let centre = DVec3::new(0.05, 0.0, 0.0);
        init.first_refinement_facing_the_travel(centre);
        let task = refining(&init);
        assert_eq!(task.pose, init.candidate(2, 0, centre));
        assert_eq!(task.remaining, 12);
        assert!(!faces_against(&task.pose, centre));
        // Once it faces the travel it is left alone.
        init.first_refinement_facing_the_travel(DVec3::new(0.1, 0.0, 0.0));
        assert_eq!(refining(&init), task);
    }

    #[test]
    fn a_candidate_with_an_elbow_folded_flat_loses_a_near_tie() {
        let rig = rig_config::default_rig().unwrap();
        let model = crate::body::humanoid(&rig.subject).unwrap();
        let (_, left_elbow) = arm_dofs(&model.skeleton, 1).unwrap();
        let bent = {
            let mut p = Pose::zero(&model.skeleton);
            p.values_mut()[left_elbow] = 1.0;
            p
        };
        let mut folded_flat = bent;
        folded_flat.values_mut()[left_elbow] = 2.6;
        let score = |overlap| FitScore { overlap, skin: 0.0 };
        // Within the tie the bent arm wins; by more than it, the folded one still does.
        let (near, clear) = (score(0.805), score(0.815));
        assert!(
            compared_score(&model, &bent, &score(0.8))
                > compared_score(&model, &folded_flat, &near)
        );
        assert!(
            compared_score(&model, &bent, &score(0.8))
                < compared_score(&model, &folded_flat, &clear)
        );
        assert_eq!(compared_score(&model, &bent, &score(0.8)), 0.8);
    }
}
