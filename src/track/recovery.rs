//! Recovery from a wrong fit: a track whose fit stays poor (the residual watch flags it, its
//! silhouette overlap stays low, or an elbow is folded flat) is re-searched locally, one
//! candidate every two frame sets: the legs swapped left for right, the arms swapped, the body turned
//! round, turned round with the legs swapped, and each arm started again from the silhouettes
//! (the best of the arm stances by score). Each candidate is refitted by a short ICP from the
//! current pose and scored (silhouette overlap and the skin explained,
//! [`FitScore`](super::init::FitScore)) against the current pose refitted the same way, on the
//! same views; a clearly better one replaces the track. Silhouettes cannot tell these apart in
//! one view, but views from different sides can.
//!
//! With fewer than [`MIN_VIEWS`] usable views there is no search. While a search runs the
//! tracker reports DEGRADED. A search that finds nothing better is not
//! repeated for [`COOLDOWN_SETS`] frame sets; a fit that stays poor for [`REINIT_AFTER_SETS`]
//! asks for a full re-initialisation. Each refit (the baseline's, once per search, then each
//! candidate's) is spread over two frame sets, half of [`CANDIDATE_ITERATIONS`] in each and
//! the second half on the newer views, so no frame set does more than that half, two overlap
//! scores and, for an arm's stances, 18 coarse ones. Nothing allocates.

use super::evidence::{usable_views, ViewEvidence};
use super::icp::{Icp, IcpSettings};
use super::init::{arm_dofs, set_arm, Initialiser, ARM_STANCES, ELBOW_TRIALS};
use crate::body::{BodyModel, JointKind, Pose, Skeleton};
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use glam::DQuat;

/// Consecutive poorly fitted frame sets before a search starts.
pub const POOR_FIT_SETS: u32 = 5;
/// Silhouette overlap below which a fit counts as poor (the lost threshold is lower).
pub const POOR_OVERLAP: f64 = 0.6;
/// ICP iterations refitting each candidate (and the baseline), over two frame sets.
pub const CANDIDATE_ITERATIONS: u32 = 12;
/// The refit's iterations in its first frame set (the rest in the second): the recovery's
/// work in one frame set stays within what a tracked one does (BENCHMARKS.md, session 18).
const FIRST_SET_ITERATIONS: u32 = CANDIDATE_ITERATIONS / 2;
/// How much more score ([`FitScore::total`](super::init::FitScore::total)) a candidate needs
/// than the refitted current pose.
pub const BETTER_BY: f64 = 0.02;
/// How much less score than a pose with a folded elbow a candidate with both elbows unfolded
/// may have and still replace it: the silhouettes barely tell them apart (a forearm folded
/// onto the upper arm hides in its outline), and no clip bends an elbow that far (sim-4cam
/// cartwheel seed 11: an arm unfolded by its re-search scored 0.772 against the folded pose's
/// 0.777 and was left, the elbow folded for 130 frame sets).
pub const UNFOLDED_TIE: f64 = 0.01;
/// Frame sets after a fruitless search before the next one.
pub const COOLDOWN_SETS: u32 = 45;
/// Consecutive poorly fitted frame sets after which the track is re-initialised.
pub const REINIT_AFTER_SETS: u32 = 150;
/// Pixel step of the scores.
const SCORE_STEP: usize = 2;
/// Fewest usable views for a search: two cannot tell the candidates apart reliably (nor the
/// initialisation's turned-round variants from the others, which it then leaves out).
pub const MIN_VIEWS: usize = 3;

/// A local alternative to the current pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Candidate {
    /// Each leg takes the other's (mirrored) angles.
    SwapLegs,
    /// Each arm takes the other's (mirrored) angles.
    SwapArms,
    /// The body turned half round about the vertical through the root.
    TurnAround,
    /// Turned round, and the legs swapped.
    TurnAroundSwapLegs,
}

/// The candidates, in the order they are tried.
pub const CANDIDATES: [Candidate; 4] = [
    Candidate::SwapLegs,
    Candidate::SwapArms,
    Candidate::TurnAround,
    Candidate::TurnAroundSwapLegs,
];

/// One frame set's try of a search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Attempt {
    /// A limb swap or turn ([`candidate_pose`]).
    Swap(Candidate),
    /// One arm (0: right, 1: left) started again from the silhouettes: the best of the arm
    /// stances by overlap, the rest of the pose kept.
    Arm(usize),
}

/// A search's tries, one per frame set.
const ATTEMPTS: [Attempt; 6] = [
    Attempt::Swap(Candidate::SwapLegs),
    Attempt::Swap(Candidate::SwapArms),
    Attempt::Swap(Candidate::TurnAround),
    Attempt::Swap(Candidate::TurnAroundSwapLegs),
    Attempt::Arm(0),
    Attempt::Arm(1),
];

/// Elbow flexion at which an arm counts as folded, radians: near the model's limit (2.6,
/// where a real elbow stops) the forearm's outline hides in the upper arm's, and ICP has
/// little to unfold it with (the clips bend their elbows to 2.05 at most).
pub const FOLDED_ELBOW: f64 = 2.5;

/// Shoulder rotations (the right arm's) an arm's re-search tries besides the
/// initialisation's: raised diagonally forwards and out (to 90° and 140°), swung back, and
/// held a little out from the side (a runner's arms, a cartwheel's).
const MORE_ARM_STANCES: [[f64; 3]; 4] = [
    [-1.1, 0.0, 1.1],
    [-1.7, 0.0, 1.7],
    [0.0, 0.0, -0.8],
    [-0.7, 0.0, 0.0],
];

/// Pixel step of the scores of the arm stances.
const STANCE_STEP: usize = 4;

/// The limb pairs a swap exchanges: (right, left) joint names.
const LEG_PAIRS: [(&str, &str); 3] = [
    ("right_hip", "left_hip"),
    ("right_knee", "left_knee"),
    ("right_ankle", "left_ankle"),
];
const ARM_PAIRS: [(&str, &str); 2] = [
    ("right_shoulder", "left_shoulder"),
    ("right_elbow", "left_elbow"),
];

/// Exchanges the angles of each (right, left) pair of `pose`, mirrored through the body's
/// sagittal plane (z ↦ −z: a ball joint's rotation vector (x, y, z) becomes (−x, −y, z), a
/// hinge about z keeps its angle).
fn swap_pairs(sk: &Skeleton, pose: &mut Pose, pairs: &[(&str, &str)]) {
    for (r, l) in pairs {
        let (Some(r), Some(l)) = (sk.joint_index(r), sk.joint_index(l)) else {
            continue;
        };
        let (jr, jl) = (&sk.joints()[r], &sk.joints()[l]);
        if jr.kind != jl.kind {
            continue;
        }
        let (sr, sl) = (jr.dof_start, jl.dof_start);
        let v = pose.values_mut();
        match jr.kind {
            JointKind::Ball => {
                let a = [v[sr], v[sr + 1], v[sr + 2]];
                let b = [v[sl], v[sl + 1], v[sl + 2]];
                v[sr..sr + 3].copy_from_slice(&[-b[0], -b[1], b[2]]);
                v[sl..sl + 3].copy_from_slice(&[-a[0], -a[1], a[2]]);
            }
            JointKind::Hinge { .. } => v.swap(sr, sl),
            JointKind::Root | JointKind::Fixed => {}
        }
    }
    pose.clamp_to_limits(sk);
}

/// `pose` mirrored through the body's sagittal plane: legs and arms swapped, and the root's
/// lean and turn mirrored too (a rotation vector (x, y, z) becomes (−x, −y, z)), the chest's
/// and neck's as well.
pub fn swap_sides(sk: &Skeleton, pose: &Pose) -> Pose {
    let mut p = *pose;
    swap_pairs(sk, &mut p, &LEG_PAIRS);
    swap_pairs(sk, &mut p, &ARM_PAIRS);
    for name in ["root", "chest", "neck"] {
        let Some(j) = sk.joint_index(name) else {
            continue;
        };
        let joint = &sk.joints()[j];
        let s = match joint.kind {
            JointKind::Root => joint.dof_start + 3,
            JointKind::Ball => joint.dof_start,
            JointKind::Hinge { .. } | JointKind::Fixed => continue,
        };
        let v = p.values_mut();
        v[s] = -v[s];
        v[s + 1] = -v[s + 1];
    }
    p.clamp_to_limits(sk);
    p
}

/// `pose` turned half round about the vertical through its root.
fn turned(pose: &Pose) -> Pose {
    let mut p = *pose;
    let q = DQuat::from_rotation_y(std::f64::consts::PI) * rotvec_to_quat(p.root_rotation());
    p.set_root_rotation(quat_to_rotvec(q));
    p
}

/// The candidate's starting pose from `pose`.
pub fn candidate_pose(sk: &Skeleton, pose: &Pose, c: Candidate) -> Pose {
    let mut p = match c {
        Candidate::TurnAround | Candidate::TurnAroundSwapLegs => turned(pose),
        Candidate::SwapLegs | Candidate::SwapArms => *pose,
    };
    match c {
        Candidate::SwapLegs | Candidate::TurnAroundSwapLegs => swap_pairs(sk, &mut p, &LEG_PAIRS),
        Candidate::SwapArms => swap_pairs(sk, &mut p, &ARM_PAIRS),
        Candidate::TurnAround => {}
    }
    p
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    /// Counting poorly fitted frame sets.
    Watching,
    /// Refitting the current pose of the search's first frame set (`pose`, half refitted).
    Baseline { pose: Pose },
    /// Trying attempt `next` of [`ATTEMPTS`]; the refitted current pose scored `baseline`;
    /// the attempt's candidate, half refitted, once its first frame set is done.
    Searching {
        next: usize,
        baseline: f64,
        started: Option<Pose>,
    },
    /// A search found nothing: the next may start after this many frame sets.
    Cooldown(u32),
}

/// What [`Recovery::check`] decided for one frame set.
#[derive(Debug, Clone, Copy, PartialEq)]
// A pose inline, not boxed: boxing would allocate in the real-time loop.
#[allow(clippy::large_enum_variant)]
pub enum Verdict {
    /// The fit is fine (or the watch is waiting): report it as it is.
    Keep,
    /// A search is under way: report the pose DEGRADED.
    Searching,
    /// A candidate won: this pose (and its overlap) replaces the track, reported DEGRADED.
    Replace(Pose, f64),
    /// The fit has been poor too long: re-initialise.
    Reinitialise,
}

/// One frame set's fit, as the recovery watch judges it.
#[derive(Debug, Clone, Copy)]
pub struct Fit<'a> {
    /// The fitted pose.
    pub pose: &'a Pose,
    /// Its mean silhouette overlap with the views.
    pub overlap: f64,
    /// The residual watch flags the track.
    pub poor_residual: bool,
}

/// The recovery watch and its search.
#[derive(Debug, Clone)]
pub struct Recovery {
    state: State,
    poor_sets: u32,
    /// Searches run and candidates adopted since start-up.
    searches: u64,
    adopted: u64,
}

impl Default for Recovery {
    fn default() -> Self {
        Self::new()
    }
}

impl Recovery {
    /// A watch with no history.
    pub fn new() -> Self {
        Recovery {
            state: State::Watching,
            poor_sets: 0,
            searches: 0,
            adopted: 0,
        }
    }

    /// Forgets the track (after an initialisation).
    pub fn restart(&mut self) {
        self.state = State::Watching;
        self.poor_sets = 0;
    }

    /// Searches started and candidates adopted since start-up.
    pub fn counts(&self) -> (u64, u64) {
        (self.searches, self.adopted)
    }

    /// Judges one frame set's `fit` on `views` and, while searching, tries the next
    /// candidate (refitted with `icp`, scored with `init`'s [`Initialiser::score`]).
    pub fn check(
        &mut self,
        model: &BodyModel,
        views: &[ViewEvidence],
        icp: &mut Icp,
        init: &mut Initialiser,
        fit: Fit<'_>,
    ) -> Verdict {
        let pose = fit.pose;
        if usable_views(views) < MIN_VIEWS {
            self.poor_sets = 0;
            if matches!(self.state, State::Searching { .. } | State::Baseline { .. }) {
                self.state = State::Watching;
            }
            return Verdict::Keep;
        }
        let poor = fit.poor_residual || fit.overlap < POOR_OVERLAP || folded(model, pose);
        self.poor_sets = if poor { self.poor_sets + 1 } else { 0 };
        if self.poor_sets >= REINIT_AFTER_SETS {
            self.restart();
            return Verdict::Reinitialise;
        }
        match self.state {
            State::Cooldown(n) => {
                self.state = if n <= 1 {
                    State::Watching
                } else {
                    State::Cooldown(n - 1)
                };
                Verdict::Keep
            }
            State::Watching if self.poor_sets < POOR_FIT_SETS => Verdict::Keep,
            State::Watching => {
                self.searches += 1;
                self.state = State::Baseline {
                    pose: refit(model, views, icp, *pose, FIRST_SET_ITERATIONS),
                };
                Verdict::Searching
            }
            State::Baseline { pose: half } => {
                let done = refit(
                    model,
                    views,
                    icp,
                    half,
                    CANDIDATE_ITERATIONS - FIRST_SET_ITERATIONS,
                );
                self.state = State::Searching {
                    next: 0,
                    baseline: init.score(model, views, &done, SCORE_STEP).total(),
                    started: None,
                };
                Verdict::Searching
            }
            State::Searching {
                next,
                baseline,
                started: None,
            } => {
                let start = match ATTEMPTS[next] {
                    Attempt::Swap(c) => candidate_pose(&model.skeleton, pose, c),
                    Attempt::Arm(side) => best_arm_stance(model, views, init, pose, side),
                };
                self.state = State::Searching {
                    next,
                    baseline,
                    started: Some(refit(model, views, icp, start, FIRST_SET_ITERATIONS)),
                };
                Verdict::Searching
            }
            State::Searching {
                next,
                baseline,
                started: Some(half),
            } => {
                let candidate = refit(
                    model,
                    views,
                    icp,
                    half,
                    CANDIDATE_ITERATIONS - FIRST_SET_ITERATIONS,
                );
                let fit = init.score(model, views, &candidate, SCORE_STEP);
                let score = fit.total();
                // The baseline is refitted on the views of the search's first frame sets; the
                // current pose's score on these views keeps the comparison fair as it moves.
                let current = init.score(model, views, pose, SCORE_STEP).total();
                let reference = baseline.max(current);
                // A folded elbow is itself the sign of a wrong fit: a candidate that unfolds it
                // need only about match the folded pose's score.
                let needed = if folded(model, pose) && !folded(model, &candidate) {
                    reference - UNFOLDED_TIE
                } else {
                    reference + BETTER_BY
                };
                if score > needed {
                    self.adopted += 1;
                    self.restart();
                    return Verdict::Replace(candidate, fit.overlap);
                }
                self.state = if next + 1 < ATTEMPTS.len() {
                    State::Searching {
                        next: next + 1,
                        baseline,
                        started: None,
                    }
                } else {
                    State::Cooldown(COOLDOWN_SETS)
                };
                Verdict::Searching
            }
        }
    }
}

/// `start` refitted to `views` by `iterations` of light-damped ICP.
fn refit(
    model: &BodyModel,
    views: &[ViewEvidence],
    icp: &mut Icp,
    start: Pose,
    iterations: u32,
) -> Pose {
    let tracking = *icp.settings();
    icp.set_settings(IcpSettings {
        max_iterations: iterations,
        ..IcpSettings::initialisation()
    });
    let mut p = start;
    icp.refine(model, views, &mut p, None);
    icp.set_settings(tracking);
    p
}

/// True when either elbow is bent to [`FOLDED_ELBOW`] or more.
pub(crate) fn folded(model: &BodyModel, pose: &Pose) -> bool {
    (0..2).any(|side| {
        arm_dofs(&model.skeleton, side).is_some_and(|(_, e)| pose.values()[e] >= FOLDED_ELBOW)
    })
}

/// `pose` with arm `side` (0: right, 1: left) in the best of the initialisation's arm stances
/// and elbow flexions by score on `views` (the left arm's stances mirrored).
fn best_arm_stance(
    model: &BodyModel,
    views: &[ViewEvidence],
    init: &mut Initialiser,
    pose: &Pose,
    side: usize,
) -> Pose {
    let sk = &model.skeleton;
    let Some(dofs) = arm_dofs(sk, side) else {
        return *pose;
    };
    let mut best = (f64::NEG_INFINITY, *pose);
    for &stance in ARM_STANCES.iter().chain(&MORE_ARM_STANCES) {
        for bend in ELBOW_TRIALS {
            let mut p = *pose;
            set_arm(&mut p, dofs, side, stance, bend);
            p.clamp_to_limits(sk);
            let score = init.score(model, views, &p, STANCE_STEP).total();
            if score > best.0 {
                best = (score, p);
            }
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::kinematics::forward_kinematics;
    use crate::body::{nominal_humanoid, MAX_JOINTS};
    use glam::{DAffine3, DVec3};

    /// Swapping the legs of a pose puts each ankle where the other one's mirror image was, and
    /// swapping twice gives the pose back.
    #[test]
    fn a_leg_swap_mirrors_the_legs_and_undoes_itself() {
        let model = nominal_humanoid().unwrap();
        let sk = &model.skeleton;
        let mut pose = Pose::zero(sk);
        let set = |p: &mut Pose, name: &str, v: [f64; 3]| {
            let j = sk.joint_index(name).unwrap();
            let s = sk.joints()[j].dof_start;
            let n = sk.joints()[j].kind.dof_count();
            p.values_mut()[s..s + n].copy_from_slice(&v[..n]);
        };
        set(&mut pose, "right_hip", [0.1, 0.2, 0.6]);
        set(&mut pose, "right_knee", [-0.9, 0.0, 0.0]);
        set(&mut pose, "left_hip", [-0.05, 0.1, -0.3]);
        set(&mut pose, "left_knee", [-0.2, 0.0, 0.0]);
        let swapped = candidate_pose(sk, &pose, Candidate::SwapLegs);
        let fk = |p: &Pose| {
            let mut t = [DAffine3::IDENTITY; MAX_JOINTS];
            forward_kinematics(sk, p, &mut t);
            t
        };
        let (a, b) = (fk(&pose), fk(&swapped));
        let mirror = |v: DVec3| DVec3::new(v.x, v.y, -v.z);
        for (r, l) in [("right_ankle", "left_ankle"), ("right_knee", "left_knee")] {
            let (r, l) = (sk.joint_index(r).unwrap(), sk.joint_index(l).unwrap());
            assert!(b[r].translation.abs_diff_eq(mirror(a[l].translation), 1e-9));
            assert!(b[l].translation.abs_diff_eq(mirror(a[r].translation), 1e-9));
        }
        let back = candidate_pose(sk, &swapped, Candidate::SwapLegs);
        for (x, y) in back.values().iter().zip(pose.values()) {
            assert!((x - y).abs() < 1e-12);
        }
    }

    /// A folded elbow counts as a poor fit; an arm's re-search changes only that arm.
    #[test]
    fn a_folded_elbow_is_noticed_and_an_arm_search_moves_that_arm_alone() {
        let model = nominal_humanoid().unwrap();
        let sk = &model.skeleton;
        let mut pose = Pose::zero(sk);
        let (_, right_elbow) = arm_dofs(sk, 0).unwrap();
        pose.values_mut()[right_elbow] = 1.6;
        assert!(!folded(&model, &pose));
        pose.values_mut()[right_elbow] = FOLDED_ELBOW + 0.05;
        assert!(folded(&model, &pose));
        // No usable views: every stance scores alike, the first is kept; the left arm and the
        // rest of the body are untouched.
        let rig = rig_config::default_rig().unwrap();
        let views: Vec<ViewEvidence> = (0..rig.cameras.len())
            .map(|i| ViewEvidence::new(&rig, i))
            .collect();
        let mut init = Initialiser::new(&model);
        let moved = best_arm_stance(&model, &views, &mut init, &pose, 0);
        let (rs, re) = arm_dofs(sk, 0).unwrap();
        for (k, (a, b)) in moved.values().iter().zip(pose.values()).enumerate() {
            if !(rs..rs + 3).contains(&k) && k != re {
                assert_eq!(a, b, "DoF {k} moved");
            }
        }
        assert!(moved.values()[re] < FOLDED_ELBOW, "still folded");
    }
}
