//! The motion-database prior (the seed's scaled motion dynamics): a database of familiar
//! motions at several speeds, matched against the recent track to predict the next pose. The
//! prediction seeds ICP and enters its energy as a soft term; when too few views are usable it
//! is the pose (flagged PREDICTED) and keeps advancing along the matched clip.

pub mod database;
pub mod recent;
pub mod search;

pub use database::{Clip, MotionDatabase};
pub use recent::{OwnMatch, RecentTrack};
pub use search::{full_scan, Match, Searcher};

use crate::body::{BodyModel, JointKind, Pose};
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use crate::motion::{generate_gait, load_bvh_motion, GaitParams};
use crate::Error;
use glam::DVec3;
use rig_config::Rig;
use std::path::Path;

/// A match whose mean weighted distance per compared frame is below this (radians) guides
/// tracking; a worse one is used only through drops.
pub const CLOSE_MATCH_RAD: f64 = 0.2;

/// The subject's own track is followed through a drop only when its match is closer than this
/// mean weighted distance per compared frame (radians): a poorer one is not the same phase of
/// the same motion. Measured on the shared jog, one cycle back: 0.57–1.0 (the spine's and
/// arms' tracking errors count too); 1.4 half a cycle back on a track gone wrong.
pub const CLOSE_OWN_RAD: f64 = 1.2;

/// How much closer than the subject's own track a database match must be to be followed
/// instead (its cost below the own match's divided by this): the own track is this subject's
/// motion at its own speed, a database clip another's, time-scaled, whose poses may match
/// while its velocities do not. On the shared jog's drop (tests/prior.rs) a run clip at 0.6 of
/// its speed matched 1 % closer than the jog one cycle earlier and carried the knees 23° off
/// in 11 frame sets; following the own track, 2°.
pub const OWN_TRACK_PREFERENCE: f64 = 1.1;

/// Bounds of the speed ratio ν/ν̄ that scales the clip's root motion.
const SPEED_RATIO_RANGE: (f64, f64) = (0.25, 4.0);

/// The database of `rig`'s `prior.motions` (or `files` when given, for an evaluation), with
/// the built-in procedural jog and, unless `builtin_walk` is false (when the built-in walk is
/// the motion under evaluation), the built-in walk, at the rig's rate.
pub fn rig_database(
    rig: &Rig,
    model: &BodyModel,
    files: Option<&[std::path::PathBuf]>,
    builtin_walk: bool,
) -> Result<MotionDatabase, Error> {
    let mut clips = Vec::new();
    let fps = rig.max_fps();
    let walk = builtin_walk.then(|| ("built-in walk", GaitParams::walking()));
    for (name, params) in walk
        .into_iter()
        .chain([("built-in jog", GaitParams::jogging())])
    {
        let p = GaitParams {
            duration: 6.0,
            fps,
            ..params
        };
        clips.push(Clip {
            name: name.to_string(),
            motion: generate_gait(model, &p)?,
        });
    }
    let files = files.unwrap_or(&rig.prior.motions);
    for path in files {
        clips.push(Clip {
            name: path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into(),
            ),
            motion: load_bvh_motion(path, &model.skeleton, &rig.subject.bvh)?,
        });
    }
    Ok(MotionDatabase::new(
        &model.skeleton,
        clips,
        fps,
        rig.prior.scale_step,
        rig.prior.match_frames,
    ))
}

/// True when `a` and `b` name the same file (or files with the same bytes).
pub fn same_motion_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) if x == y => return true,
        _ => {}
    }
    match (std::fs::read(a), std::fs::read(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// The prior's state while tracking: the recent tracked poses, the current match, and the
/// prediction it makes. Sized at start-up; nothing allocates per frame.
pub struct MotionPrior {
    db: MotionDatabase,
    searcher: Searcher,
    /// Feature vectors of the last (m − 1)·k + 1 tracked frames, newest first.
    recent: Vec<f32>,
    /// The m of them a match compares, newest first.
    history: Vec<f32>,
    /// Root positions of the last two tracked frames, newest first (for the current speed).
    roots: [DVec3; 2],
    filled: usize,
    current: Option<Match>,
    /// The subject's own recent track, and the best match of its newest frames in it.
    own_track: RecentTrack,
    own: Option<OwnMatch>,
    /// The rig file's prior weight.
    pub weight: f64,
    scratch: Vec<f32>,
}

impl MotionPrior {
    /// A prior over `db` with soft-term weight `weight`.
    pub fn new(db: MotionDatabase, weight: f64) -> Self {
        let (d, m) = (db.dims, db.match_frames);
        MotionPrior {
            searcher: Searcher::new(&db),
            recent: vec![0.0; d * (db.reach() + 1)],
            history: vec![0.0; d * m],
            roots: [DVec3::ZERO; 2],
            filled: 0,
            current: None,
            own_track: RecentTrack::new(d, m, db.fps),
            own: None,
            weight,
            scratch: vec![0.0; d],
            db,
        }
    }

    /// The database.
    pub fn database(&self) -> &MotionDatabase {
        &self.db
    }

    /// True when the current match is close enough to guide tracking: a mean weighted
    /// distance per compared frame below [`CLOSE_MATCH_RAD`].
    pub fn is_close(&self) -> bool {
        self.current
            .is_some_and(|m| (m.cost as f64) < CLOSE_MATCH_RAD * self.db.match_frames as f64)
    }

    /// The current match, if any.
    pub fn current(&self) -> Option<Match> {
        self.current
    }

    /// Forgets the history (after the track is lost).
    pub fn reset(&mut self) {
        self.filled = 0;
        self.current = None;
        self.own_track.clear();
        self.own = None;
    }

    /// The best match of the newest frames in the subject's own recent track, if any.
    pub fn own_match(&self) -> Option<OwnMatch> {
        self.own
    }

    /// True when the subject's own track matches better than the database, or nearly as well
    /// ([`OWN_TRACK_PREFERENCE`]): predictions then follow what the subject did one cycle
    /// earlier.
    pub fn follows_own_track(&self) -> bool {
        let close = CLOSE_OWN_RAD * self.db.match_frames as f64;
        match (self.own, self.current) {
            (Some(o), _) if o.cost as f64 >= close => false,
            (Some(o), Some(c)) => f64::from(o.cost) < OWN_TRACK_PREFERENCE * f64::from(c.cost),
            (Some(_), None) => true,
            _ => false,
        }
    }

    /// Adds a tracked pose and re-matches once m tracked frames are known.
    pub fn observe(&mut self, pose: &Pose) {
        let (d, m, n) = (self.db.dims, self.db.match_frames, self.db.reach() + 1);
        self.recent.copy_within(0..d * (n - 1), d);
        database::pose_features(pose, &self.db.weights, &mut self.scratch);
        self.recent[..d].copy_from_slice(&self.scratch);
        self.roots[1] = self.roots[0];
        self.roots[0] = pose.root_translation();
        self.own_track.push(pose, &self.db.weights);
        self.own = self.own_track.best();
        self.filled = (self.filled + 1).min(n);
        if self.filled < n {
            return;
        }
        for v in 0..m {
            let k = v * database::MATCH_STRIDE;
            self.history[v * d..(v + 1) * d].copy_from_slice(&self.recent[k * d..(k + 1) * d]);
        }
        let hint = self.current.map(|c| (c.copy, c.frame + 1));
        self.current = self.searcher.best(&self.db, &self.history, hint);
    }

    /// Moves the match on one frame without an observation (a frame set with too few views):
    /// the prediction keeps advancing along the matched clip at its speed.
    pub fn advance(&mut self) {
        if let Some(c) = &mut self.current {
            if c.frame + 2 < self.db.copies[c.copy].len {
                c.frame += 1;
            }
        }
        if let Some(o) = &mut self.own {
            o.advance();
        }
    }

    /// The prediction for the next frame set from `last` (the newest pose, tracked or
    /// predicted) along the database match: joints moved by the matched clip's change from
    /// frame j to j + 1 (ball joints as rotations), the root by the clip's root motion over that
    /// frame expressed in the root's own frame (the seed's g·ξ·g⁻¹) and scaled by the current
    /// root speed over the clip's (ν/ν̄). `None` without a match.
    pub fn predict(&self, model: &BodyModel, last: &Pose) -> Option<Pose> {
        let c = self.current?;
        let copy = self.db.copies[c.copy];
        let motion = &self.db.clips[copy.clip].motion;
        let sk = &model.skeleton;
        let fps = self.db.fps;
        // At the end of a clip the motion stops rather than repeating its last step.
        let next = (c.frame + 1).min(copy.len - 1);
        let t0 = c.frame as f64 * copy.scale / fps;
        let t1 = next as f64 * copy.scale / fps;
        let (a, b) = (motion.sample(sk, t0), motion.sample(sk, t1));
        let clip_speed = horizontal(b.root_translation() - a.root_translation()).length() * fps;
        let ratio = if self.filled >= 2 && clip_speed > 0.05 {
            let ours = horizontal(self.roots[0] - self.roots[1]).length() * fps;
            (ours / clip_speed).clamp(SPEED_RATIO_RANGE.0, SPEED_RATIO_RANGE.1)
        } else {
            1.0
        };
        stepped(model, last, &a, &b, ratio)
    }

    /// The prediction from `last` along the subject's own track (the step the subject made
    /// one cycle earlier, at its own speed), when it matches better than the database
    /// ([`follows_own_track`](Self::follows_own_track)); `None` otherwise.
    pub fn predict_along_own_track(&self, model: &BodyModel, last: &Pose) -> Option<Pose> {
        let o = self.own.filter(|_| self.follows_own_track())?;
        let a = self.own_track.pose_between(&model.skeleton, o.age)?;
        let b = self.own_track.pose_between(&model.skeleton, o.age - 1.0)?;
        stepped(model, last, &a, &b, 1.0)
    }

    /// The prediction through a frame set with too few views: along the subject's own track
    /// when it matches better than the database, else `database`, which is
    /// [`predict`](Self::predict) from the same `last` (the caller has it already: the tracker
    /// predicts along the database every frame set).
    pub fn predict_through_drop(
        &self,
        model: &BodyModel,
        last: &Pose,
        database: Option<Pose>,
    ) -> Option<Pose> {
        self.predict_along_own_track(model, last).or(database)
    }
}

/// `last` moved by the step from `a` to `b`: joints by the change (ball joints as rotations),
/// the root by `a`'s motion to `b` in `a`'s root frame, carried to `last`'s and its
/// translation scaled by `ratio`. `None` if the result is not finite.
fn stepped(model: &BodyModel, last: &Pose, a: &Pose, b: &Pose, ratio: f64) -> Option<Pose> {
    let sk = &model.skeleton;
    let mut p = *last;
    for joint in sk.joints() {
        let s = joint.dof_start;
        match joint.kind {
            JointKind::Ball => {
                let step = rotvec_to_quat(DVec3::from_slice(&a.values()[s..s + 3])).inverse()
                    * rotvec_to_quat(DVec3::from_slice(&b.values()[s..s + 3]));
                let q = rotvec_to_quat(DVec3::from_slice(&last.values()[s..s + 3])) * step;
                p.values_mut()[s..s + 3].copy_from_slice(&quat_to_rotvec(q).to_array());
            }
            JointKind::Hinge { .. } => {
                p.values_mut()[s] = last.values()[s] + (b.values()[s] - a.values()[s]);
            }
            JointKind::Root | JointKind::Fixed => {}
        }
    }
    // Root: the motion over one frame in its own root frame, carried to ours.
    let (qa, qb) = (
        rotvec_to_quat(a.root_rotation()),
        rotvec_to_quat(b.root_rotation()),
    );
    let local_turn = qa.inverse() * qb;
    let local_step = qa.inverse() * (b.root_translation() - a.root_translation());
    let q = rotvec_to_quat(last.root_rotation());
    p.set_root_translation(last.root_translation() + q * (local_step * ratio));
    p.set_root_rotation(quat_to_rotvec(q * local_turn));
    p.clamp_to_limits(sk);
    p.is_finite().then_some(p)
}

fn horizontal(v: DVec3) -> DVec3 {
    DVec3::new(v.x, 0.0, v.z)
}
