//! `rigtrack eval`: runs the simulated rig on a motion, tracks it from the first frame set with
//! automatic initialisation, and compares every pose with the ground truth. The rendered
//! subject's shape differs from the tracker's model (the rig's `sim` perturbations), and the
//! frames carry the rig's noise, drift and shadows.

pub mod metrics;
pub mod plot;
pub mod report;
pub mod suite;

use crate::body::BodyModel;
use crate::capture::sim::{SimCamera, SimWorld};
use crate::capture::{CaptureError, FrameMeta, FrameSource};
use crate::motion::Motion;
use crate::pipeline::FrameSetStep;
use crate::segment::FrameIn;
use crate::track::TrackOutput;
use crate::Error;
use firmware_host::PoseStatus;
use indicatif::{ProgressBar, ProgressStyle};
use metrics::{frame_errors, mean, percentile, FrameErrors, MetricJoints};
use rig_config::faults::DropRule;
use rig_config::Rig;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// How to run an evaluation.
#[derive(Debug, Clone, Default)]
pub struct EvalOptions {
    /// Frame sets to evaluate (default: the whole motion from `start`).
    pub frames: Option<u64>,
    /// First frame set of the motion (at the rig's camera rate).
    pub start: u64,
    /// Sensor noise, grey levels (default: the rig's).
    pub noise: Option<f64>,
    /// Shape perturbation: segment lengths by ±FRAC, radii by ±3·FRAC (default: the rig's).
    pub perturb: Option<f64>,
    /// Frame drops, frame sets counted from the first evaluated one.
    pub drops: Vec<DropRule>,
    /// Seed of the simulation (default: the rig's).
    pub seed: Option<u64>,
    /// Write metrics, per-frame CSV, the knee plot and overlays here.
    pub report: Option<PathBuf>,
    /// Refine masks by the level set at the predicted pose.
    pub refine_masks: bool,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Use the motion-database prior.
    pub prior: bool,
    /// The database's clips (default: the rig's `prior.motions`); the built-in gait is added.
    pub prior_motions: Option<Vec<PathBuf>>,
    /// The BVH file under evaluation (`None`: the built-in walk), which the database must not
    /// contain.
    pub motion_file: Option<PathBuf>,
    /// Give each frame set the rig's `tracker.budget_ms` as the real-time loop does (the
    /// accuracy then depends on how fast this machine is at the time).
    pub budget: bool,
    /// The simulated subject's model (default: the rig's `sim.subject.model`).
    pub subject: Option<rig_config::SubjectModel>,
    /// The mesh subject's build targets and weights (default: the rig's
    /// `sim.subject.build`).
    pub build: Option<Vec<(String, f64)>>,
    /// Initialise in the frame set that needs it, as a replay as fast as it goes does
    /// (default: spread over frame sets, a bounded share each, as in real time).
    pub init_at_once: bool,
    /// Start the track from the true pose in the first evaluated frame set instead of
    /// initialising: the error the track settles at is then the fit's own (the tracker's
    /// shapes against the subject's), with no search in it.
    pub start_from_truth: bool,
}

/// The result of one frame set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRecord {
    /// Frame set index from the first evaluated one.
    pub frame: u64,
    /// What the tracker did.
    pub output: TrackOutput,
    /// Errors against the ground truth.
    pub errors: FrameErrors,
    /// Segmentation + tracking time, milliseconds.
    pub track_ms: f64,
    /// True inside a `--drop` window.
    pub in_drop: bool,
    /// Cameras whose frame arrived.
    pub views_present: usize,
}

/// The summary `--json` prints (keys documented in the README).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalMetrics {
    /// Frame sets evaluated.
    pub frames: u64,
    /// Frame sets fitted to the images (TRACKED or DEGRADED).
    pub frames_tracked: u64,
    /// Of those, the ones reported DEGRADED (fewer views, the time budget, a poor fit).
    pub frames_degraded: u64,
    /// Frame sets reported as the prediction (PREDICTED).
    pub frames_predicted: u64,
    /// Frame sets without a pose (LOST).
    pub frames_lost: u64,
    /// Mean absolute error of both knee flexion angles over the frame sets with a pose (not
    /// LOST, as [`EvalMetrics::mpjpe_mm`]), degrees; NaN when none has one.
    pub knee_mae_deg: f64,
    /// The same over the frame sets with a pose inside drop windows (`None` without windows
    /// or without a pose in them).
    pub knee_mae_deg_drops: Option<f64>,
    /// Frame sets after a drop window's end until the pose is fitted to the images again with
    /// its joint position error back within [`RECOVERED_MPJPE_RATIO`] × the median of the fitted
    /// frame sets outside the windows; the worst window's (1 = the first set after the drop).
    /// A window never recovered from counts every remaining set plus one. `None` without
    /// windows.
    pub recovery_sets: Option<u64>,
    /// Mean absolute error of both elbow flexion angles over the frame sets with a pose,
    /// degrees; NaN when none has one.
    pub elbow_mae_deg: f64,
    /// Mean absolute joint-angle error over all joints and the frame sets with a pose,
    /// degrees; NaN when none has one.
    pub joint_mae_deg: f64,
    /// Mean per-joint position error over the frame sets with a pose (not LOST), millimetres;
    /// NaN (`null` in the JSON) when no frame set has one.
    pub mpjpe_mm: f64,
    /// Fraction of the evaluated frame sets whose pose is within [`PCK_MM`] MPJPE; a set
    /// without a pose (LOST) is a miss.
    pub pck50: f64,
    /// The longest run of consecutive misses (LOST or beyond [`PCK_MM`]) after the first
    /// fitted frame set, frame sets.
    pub worst_miss_run: u64,
    /// Frame sets before the first fitted pose (TRACKED or DEGRADED); all of them when none.
    pub init_sets: u64,
    /// Mean root position error over the frame sets with a pose, millimetres (NaN, `null`,
    /// when none has one).
    pub root_err_mm: f64,
    /// Mean over the frame sets with a pose of [`FrameErrors::offset_mm`]: the tracked body's
    /// systematic shift from the true one (world x, y up, z), millimetres (NaN when none).
    pub offset_mm: [f64; 3],
    /// Frame sets per second of the whole loop, rendering included.
    pub fps: f64,
    /// Median segmentation + tracking time per frame set, milliseconds.
    pub track_ms_p50: f64,
    /// 99th percentile of the same, milliseconds.
    pub track_ms_p99: f64,
    /// The longest frame set's segmentation + tracking time, milliseconds.
    pub track_ms_max: f64,
    /// Actor calibration's state at the end (`calibrating`, `frozen`, `off`).
    pub calibration: &'static str,
    /// Recovery searches started (a fit that stayed poor).
    pub recovery_searches: u64,
    /// Of those, the searches whose candidate replaced the track.
    pub recovery_adopted: u64,
    /// Forearm twists that replaced the track (the twist check).
    pub twists_adopted: u64,
    /// The tracker's body dimensions at the end, against the rig file's and the simulated
    /// subject's.
    pub body_model: Vec<DimensionReport>,
    /// Mean position error of each joint over the frame sets with a pose, by the tracker's
    /// joint names, millimetres (NaN when no set has a pose).
    pub mpjpe_by_joint_mm: Vec<(String, f64)>,
}

/// One body dimension at the end of an evaluation, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DimensionReport {
    /// The dimension's name (`thigh.length`, `hips.width`, ...).
    pub name: &'static str,
    /// The rig file's value.
    pub start: f64,
    /// The tracker's value at the end.
    pub estimate: f64,
    /// The simulated subject's skeleton's value, for lengths between joints and widths
    /// (`None` for radii and end segments, which the mesh has no counterpart of).
    pub truth: Option<f64>,
    /// The rig file pins it.
    pub pinned: bool,
}

/// The tracker's dimensions against the rendered subject's (`truth`).
pub fn dimension_reports(
    tracker: &crate::track::Tracker,
    truth: &BodyModel,
) -> Vec<DimensionReport> {
    use crate::body::{BodyPart, Dimension};
    tracker
        .calibration()
        .estimates(tracker.model())
        .iter()
        .map(|e| {
            let comparable = match e.dimension {
                Dimension::Length(p) => {
                    !matches!(p, BodyPart::Head | BodyPart::Foot | BodyPart::Hand)
                }
                Dimension::Radius(_) => false,
                Dimension::HipWidth | Dimension::ShoulderWidth | Dimension::ShoulderHeight => true,
            };
            DimensionReport {
                name: e.dimension.name(),
                start: e.start,
                estimate: e.value,
                truth: comparable
                    .then(|| truth.dimension(e.dimension))
                    .filter(|v| *v > 0.0),
                pinned: e.pinned,
            }
        })
        .collect()
}

/// The joint-position error within which a pose counts as right for [`EvalMetrics::pck50`],
/// millimetres.
pub const PCK_MM: f64 = 50.0;

impl EvalMetrics {
    /// The metrics as one JSON object.
    pub fn to_json(&self) -> serde_json::Value {
        let r = |v: f64| (v * 1000.0).round() / 1000.0;
        serde_json::json!({
            "frames": self.frames,
            "frames_tracked": self.frames_tracked,
            "frames_degraded": self.frames_degraded,
            "frames_predicted": self.frames_predicted,
            "frames_lost": self.frames_lost,
            "knee_mae_deg": r(self.knee_mae_deg),
            "knee_mae_deg_drops": self.knee_mae_deg_drops.map(r),
            "recovery_sets": self.recovery_sets,
            "elbow_mae_deg": r(self.elbow_mae_deg),
            "joint_mae_deg": r(self.joint_mae_deg),
            "mpjpe_mm": r(self.mpjpe_mm),
            "pck50": r(self.pck50),
            "worst_miss_run": self.worst_miss_run,
            "init_sets": self.init_sets,
            "root_err_mm": r(self.root_err_mm),
            "offset_mm": self.offset_mm.map(r),
            "fps": r(self.fps),
            "track_ms_p50": r(self.track_ms_p50),
            "track_ms_p99": r(self.track_ms_p99),
            "track_ms_max": r(self.track_ms_max),
            "calibration": self.calibration,
            "recovery_searches": self.recovery_searches,
            "recovery_adopted": self.recovery_adopted,
            "twists_adopted": self.twists_adopted,
            "body_model": self
                .body_model
                .iter()
                .map(|d| {
                    (
                        d.name.to_string(),
                        serde_json::json!({
                            "start_m": r(d.start),
                            "estimate_m": r(d.estimate),
                            "truth_m": d.truth.map(r),
                            "pinned": d.pinned,
                        }),
                    )
                })
                .collect::<serde_json::Map<String, serde_json::Value>>(),
            "mpjpe_by_joint_mm": self
                .mpjpe_by_joint_mm
                .iter()
                .map(|(name, mm)| (name.clone(), serde_json::json!(r(*mm))))
                .collect::<serde_json::Map<String, serde_json::Value>>(),
        })
    }
}

/// Everything an evaluation produced.
#[derive(Debug, Clone)]
pub struct EvalRun {
    /// The summary.
    pub metrics: EvalMetrics,
    /// One record per evaluated frame set.
    pub frames: Vec<FrameRecord>,
    /// Drop windows (first, last frame set), for plots.
    pub drop_windows: Vec<(u64, u64)>,
}

/// The rig as the evaluation simulates it: noise, perturbation, seed and drops applied, the
/// drop windows moved past the empty frames that teach the background.
pub fn eval_rig(rig: &Rig, options: &EvalOptions) -> Rig {
    let mut rig = rig.clone();
    if let Some(n) = options.noise {
        rig.sim.noise_sigma = n.max(0.0);
    }
    if let Some(p) = options.perturb {
        rig.sim.length_perturbation = p.clamp(0.0, 0.3);
        rig.sim.radius_perturbation = (3.0 * p).clamp(0.0, 0.6);
    }
    if let Some(s) = options.seed {
        rig.sim.seed = s;
    }
    if let Some(model) = options.subject {
        rig.sim.subject.model = model;
    }
    if let Some(build) = &options.build {
        rig.sim.subject.build = build.clone();
    }
    // The background is learned from the empty room: a rig whose room is never empty (the
    // default `sim.empty_frames` is 0) would learn the subject into its background and then
    // not see it (sim-8cam until session 10).
    rig.sim.empty_frames = rig
        .sim
        .empty_frames
        .max(u64::from(rig.segmentation.learn_frames));
    // Random drops hit the empty room too: make it last until every camera can have learned
    // its background (the learning frames over the chance of a frame arriving, and a margin).
    for d in &options.drops {
        if let DropRule::Random { probability } = d {
            let arriving = (1.0 - probability).max(0.05);
            let needed = (f64::from(rig.segmentation.learn_frames) / arriving).ceil() as u64 + 10;
            rig.sim.empty_frames = rig.sim.empty_frames.max(needed);
        }
    }
    let skip = rig.sim.empty_frames;
    rig.sim.drops.extend(options.drops.iter().map(|d| match d {
        DropRule::Window {
            cameras,
            first,
            last,
        } => DropRule::Window {
            cameras: cameras.clone(),
            first: first + skip,
            last: last + skip,
        },
        other => other.clone(),
    }));
    rig
}

/// The part of `motion` (any rate) from frame set `start` for `frames` frame sets at the rig's
/// camera rate.
pub fn eval_motion(rig: &Rig, motion: &Motion, options: &EvalOptions) -> Result<Motion, Error> {
    let body = crate::body::humanoid(&rig.subject)?;
    let at_rate = motion.resampled(&body.skeleton, rig.max_fps());
    let all = at_rate.frames();
    let start = (options.start as usize).min(all.len());
    let end = options
        .frames
        .map_or(all.len(), |n| (start + n as usize).min(all.len()));
    if end <= start {
        return Err(Error::Unsupported(format!(
            "the motion has {} frame sets at {} fps; --start {} leaves none to evaluate",
            all.len(),
            rig.max_fps(),
            options.start
        )));
    }
    Ok(Motion::new(at_rate.frame_time(), all[start..end].to_vec()))
}

/// One camera's frame waiting to join its frame set.
struct Pending {
    meta: Option<FrameMeta>,
    /// The metadata of the frame in `buf`, once one was taken.
    taken: Option<FrameMeta>,
    buf: Vec<u8>,
    ended: bool,
}

/// Reads camera `c`'s frame with sequence `seq` into its buffer; false when it is missing
/// (dropped, stopped, damaged).
fn frame_for(source: &mut SimCamera, pending: &mut Pending, seq: u64) -> bool {
    loop {
        if pending.meta.is_none() {
            if pending.ended {
                return false;
            }
            match source.next_frame(&mut pending.buf) {
                Ok(meta) => pending.meta = Some(meta),
                Err(CaptureError::EndOfStream { .. }) => {
                    pending.ended = true;
                    return false;
                }
                Err(_) => return false,
            }
        }
        let Some(meta) = pending.meta else {
            return false;
        };
        if meta.sequence < seq {
            pending.meta = None;
            continue;
        }
        if meta.sequence > seq {
            return false;
        }
        pending.meta = None;
        pending.taken = Some(meta);
        return !meta.error_flag && meta.bytes_used >= source.format().frame_bytes();
    }
}

/// Runs the evaluation of `motion` (the whole clip; [`eval_motion`] cuts it) on `rig` (already
/// adjusted by [`eval_rig`]).
pub fn run_eval(rig: &Rig, motion: &Motion, options: &EvalOptions) -> Result<EvalRun, Error> {
    let world = Arc::new(SimWorld::new(rig, motion)?);
    let mut sources = world.sources();
    let mut step = FrameSetStep::new(rig)?;
    if options.budget {
        step.tracker_mut().set_budget(rig.tracker.budget());
    }
    step.tracker_mut().set_refine_masks(options.refine_masks);
    step.tracker_mut()
        .set_spread_initialisation(!options.init_at_once);
    if options.prior {
        let files = options
            .prior_motions
            .as_deref()
            .unwrap_or(&rig.prior.motions);
        if let Some(m) = &options.motion_file {
            if let Some(f) = files.iter().find(|f| crate::prior::same_motion_file(f, m)) {
                return Err(Error::Unsupported(format!(
                    "the prior's database contains the motion under evaluation ({}); an evaluation must be on a held-out motion: choose the database with --prior-motions, or --prior off",
                    f.display()
                )));
            }
        }
        let db = crate::prior::rig_database(
            rig,
            step.tracker().model(),
            Some(files),
            options.motion_file.is_some(),
        )?;
        step.tracker_mut()
            .set_prior(Some(crate::prior::MotionPrior::new(db, rig.prior.weight)));
    }
    let joints = MetricJoints::of(step.tracker().model()).ok_or_else(|| {
        Error::Unsupported("eval needs the default humanoid (knees and elbows by name)".into())
    })?;
    let empty = world.empty_frames();
    let total = world.frame_count(0);
    let evaluated = total.saturating_sub(empty);
    let mut pending: Vec<Pending> = sources
        .iter()
        .map(|s| Pending {
            meta: None,
            taken: None,
            buf: vec![0; s.format().frame_bytes()],
            ended: false,
        })
        .collect();
    let drop_windows: Vec<(u64, u64)> = options
        .drops
        .iter()
        .filter_map(|d| match d {
            DropRule::Window { first, last, .. } => Some((*first, *last)),
            DropRule::Random { .. } => None,
        })
        .collect();
    let bar = if options.progress {
        ProgressBar::new(evaluated)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "tracking {bar:40} {pos}/{len} frame sets ({per_sec}, {eta} left) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut report = match &options.report {
        Some(dir) => Some(report::ReportWriter::new(dir, rig, evaluated)?),
        None => None,
    };
    let mut frames = Vec::with_capacity(evaluated as usize);
    let mut loop_start = None;
    let mut present = vec![false; sources.len()];
    for seq in 0..total {
        if seq == empty {
            loop_start = Some(Instant::now());
        }
        for (c, (source, p)) in sources.iter_mut().zip(pending.iter_mut()).enumerate() {
            present[c] = frame_for(source, p, seq);
        }
        let views: Vec<Option<FrameIn<'_>>> = pending
            .iter()
            .zip(&present)
            .map(|(p, &ok)| {
                let meta = p.taken.filter(|_| ok)?;
                Some(FrameIn {
                    pixels: p.buf.as_slice(),
                    sequence: meta.sequence,
                    timestamp_us: meta.timestamp_us,
                })
            })
            .collect();
        if options.start_from_truth && seq == empty {
            if let Some(truth) = world.ground_truth_pose(0, seq) {
                step.tracker_mut().reset_to(truth);
            }
        }
        let t0 = Instant::now();
        let output = step.step(&views).track;
        let track_ms = t0.elapsed().as_secs_f64() * 1e3;
        if seq < empty {
            continue;
        }
        let frame = seq - empty;
        let Some(truth) = world.ground_truth_pose(0, seq) else {
            continue;
        };
        let errors = frame_errors(
            step.tracker().model(),
            &world.rendered_body,
            &joints,
            &output.pose,
            &truth,
        );
        let record = FrameRecord {
            frame,
            output,
            errors,
            track_ms,
            in_drop: drop_windows.iter().any(|&(a, b)| (a..=b).contains(&frame)),
            views_present: present.iter().filter(|&&p| p).count(),
        };
        if let Some(r) = report.as_mut() {
            r.frame(&record, step.tracker(), &pending, &present, &truth)?;
        }
        frames.push(record);
        bar.inc(1);
        if frame % 30 == 0 {
            bar.set_message(format!(
                "knee error {:.1} deg",
                mean(
                    frames
                        .iter()
                        .map(|f| 0.5 * (f.errors.knee_deg[0] + f.errors.knee_deg[1]))
                )
                .unwrap_or(0.0)
            ));
        }
    }
    bar.finish_and_clear();
    let wall = loop_start.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let mut metrics = summarise(&frames, &drop_windows, wall);
    metrics.calibration = step.tracker().calibration().state().name();
    metrics.body_model = dimension_reports(step.tracker(), &world.rendered_body);
    metrics.mpjpe_by_joint_mm = mpjpe_by_joint(&frames, step.tracker().model());
    (metrics.recovery_searches, metrics.recovery_adopted) = step.tracker().recovery_counts();
    metrics.twists_adopted = step.tracker().twists_adopted();
    let run = EvalRun {
        metrics,
        frames,
        drop_windows,
    };
    if let Some(r) = report.as_mut() {
        r.finish(&run)?;
    }
    Ok(run)
}

/// A pose after a drop counts as recovered once its joint position error is within this
/// factor of the median outside the drops.
pub const RECOVERED_MPJPE_RATIO: f64 = 1.5;

/// The mean position error of each of `model`'s joints over the frame sets with a pose.
fn mpjpe_by_joint(frames: &[FrameRecord], model: &BodyModel) -> Vec<(String, f64)> {
    let posed = || {
        frames
            .iter()
            .filter(|f| f.output.status != PoseStatus::Lost)
    };
    model
        .skeleton
        .joints()
        .iter()
        .enumerate()
        .map(|(k, joint)| {
            let mm = mean(posed().map(|f| f.errors.joint_mm[k])).unwrap_or(f64::NAN);
            (joint.name.to_string(), mm)
        })
        .collect()
}

fn is_fitted(f: &FrameRecord) -> bool {
    matches!(f.output.status, PoseStatus::Tracked | PoseStatus::Degraded)
}

/// See [`EvalMetrics::recovery_sets`].
fn recovery_sets(frames: &[FrameRecord], windows: &[(u64, u64)]) -> Option<u64> {
    let mut normal: Vec<f64> = frames
        .iter()
        .filter(|f| !f.in_drop && is_fitted(f))
        .map(|f| f.errors.mpjpe_mm)
        .collect();
    let limit = RECOVERED_MPJPE_RATIO * percentile(&mut normal, 50.0);
    windows
        .iter()
        .map(|&(_, end)| {
            let mut after = frames.iter().filter(|f| f.frame > end);
            let recovered =
                |f: &FrameRecord| is_fitted(f) && !f.in_drop && f.errors.mpjpe_mm <= limit;
            let sets = match after.position(recovered) {
                Some(k) => k + 1,
                None => frames.iter().filter(|f| f.frame > end).count() + 1,
            };
            sets as u64
        })
        .max()
}

/// The summary of `frames` evaluated in `wall` seconds, with `--drop` windows `windows`
/// (first and last frame set of each).
pub fn summarise(frames: &[FrameRecord], windows: &[(u64, u64)], wall: f64) -> EvalMetrics {
    let count = |s: PoseStatus| frames.iter().filter(|f| f.output.status == s).count() as u64;
    let knee = |f: &FrameRecord| 0.5 * (f.errors.knee_deg[0] + f.errors.knee_deg[1]);
    let posed = || {
        frames
            .iter()
            .filter(|f| f.output.status != PoseStatus::Lost)
    };
    let mut times: Vec<f64> = frames.iter().map(|f| f.track_ms).collect();
    EvalMetrics {
        frames: frames.len() as u64,
        frames_tracked: count(PoseStatus::Tracked) + count(PoseStatus::Degraded),
        frames_degraded: count(PoseStatus::Degraded),
        frames_predicted: count(PoseStatus::Predicted),
        frames_lost: count(PoseStatus::Lost),
        // The angle errors over the sets with a pose, as the MPJPE: a LOST set has none (it
        // used to enter them at the rest pose's angles, which on a 48-set run with its 9
        // initialisation sets doubled the knee error).
        knee_mae_deg: mean(posed().map(knee)).unwrap_or(f64::NAN),
        knee_mae_deg_drops: mean(posed().filter(|f| f.in_drop).map(knee)),
        recovery_sets: recovery_sets(frames, windows),
        elbow_mae_deg: mean(posed().map(|f| 0.5 * (f.errors.elbow_deg[0] + f.errors.elbow_deg[1])))
            .unwrap_or(f64::NAN),
        joint_mae_deg: mean(posed().map(|f| f.errors.joint_deg)).unwrap_or(f64::NAN),
        mpjpe_mm: mean(posed().map(|f| f.errors.mpjpe_mm))
            // No pose at all is no error of 0 mm: NaN, which the JSON prints as null.
            .unwrap_or(f64::NAN),
        pck50: if frames.is_empty() {
            0.0
        } else {
            frames.iter().filter(|f| !is_miss(f)).count() as f64 / frames.len() as f64
        },
        worst_miss_run: worst_miss_run(frames),
        init_sets: frames.iter().position(is_fitted).unwrap_or(frames.len()) as u64,
        // Over the sets with a pose, as the MPJPE (a LOST set repeats a pose or the origin).
        root_err_mm: mean(posed().map(|f| f.errors.root_mm)).unwrap_or(f64::NAN),
        offset_mm: [0, 1, 2]
            .map(|axis| mean(posed().map(|f| f.errors.offset_mm[axis])).unwrap_or(f64::NAN)),
        fps: if wall > 0.0 {
            frames.len() as f64 / wall
        } else {
            0.0
        },
        track_ms_p50: percentile(&mut times, 50.0),
        track_ms_p99: percentile(&mut times, 99.0),
        track_ms_max: times.iter().copied().fold(0.0, f64::max),
        calibration: "off",
        recovery_searches: 0,
        recovery_adopted: 0,
        twists_adopted: 0,
        body_model: Vec::new(),
        mpjpe_by_joint_mm: Vec::new(),
    }
}

/// A frame set whose pose is missing (LOST) or beyond [`PCK_MM`] of the truth (a NaN error
/// counts as beyond).
fn is_miss(f: &FrameRecord) -> bool {
    let within = f.errors.mpjpe_mm.is_finite() && f.errors.mpjpe_mm <= PCK_MM;
    f.output.status == PoseStatus::Lost || !within
}

/// The longest run of consecutive misses after the first fitted frame set.
fn worst_miss_run(frames: &[FrameRecord]) -> u64 {
    let Some(first) = frames.iter().position(is_fitted) else {
        return 0;
    };
    let (mut worst, mut run) = (0u64, 0u64);
    for f in &frames[first..] {
        if is_miss(f) {
            run += 1;
            worst = worst.max(run);
        } else {
            run = 0;
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{nominal_humanoid, Pose};

    /// A frame set with `status` and joint position error `mm`.
    fn record(frame: u64, status: PoseStatus, mm: f64) -> FrameRecord {
        let model = nominal_humanoid().unwrap();
        FrameRecord {
            frame,
            output: TrackOutput {
                pose: Pose::zero(&model.skeleton),
                status,
                views_used: 4,
                iterations: 3,
                rms_px: 1.0,
                overlap: 0.8,
                initialised: false,
                segment_ms: 1.0,
                budget_cut: false,
            },
            errors: FrameErrors {
                mpjpe_mm: mm,
                ..FrameErrors::default()
            },
            track_ms: frame as f64,
            in_drop: false,
            views_present: 4,
        }
    }

    #[test]
    fn robustness_metrics_count_misses_runs_and_the_start() {
        use PoseStatus::{Degraded, Lost, Predicted, Tracked};
        // Lost while initialising (2), fitted, then a run of three misses (far, lost, far),
        // one right prediction, a miss, a right one.
        let frames = [
            record(0, Lost, 900.0),
            record(1, Lost, 900.0),
            record(2, Tracked, 20.0),
            record(3, Degraded, 80.0),
            record(4, Lost, 10.0),
            record(5, Tracked, 51.0),
            record(6, Predicted, 30.0),
            record(7, Tracked, 60.0),
            record(8, Tracked, 40.0),
        ];
        let m = summarise(&frames, &[], 1.0);
        assert_eq!(m.init_sets, 2);
        assert_eq!(m.worst_miss_run, 3, "frames 3, 4 (lost) and 5 (51 mm)");
        // Right: 2, 6, 8.
        assert!((m.pck50 - 3.0 / 9.0).abs() < 1e-12, "{}", m.pck50);
        // Over the sets with a pose only (the three LOST ones left out).
        let with_pose = [20.0, 80.0, 51.0, 30.0, 60.0, 40.0];
        let expected = with_pose.iter().sum::<f64>() / with_pose.len() as f64;
        assert!((m.mpjpe_mm - expected).abs() < 1e-9, "{}", m.mpjpe_mm);
        assert_eq!(m.track_ms_max, 8.0);
        // Never fitted: every set is initialisation, no run after it.
        let never = summarise(&frames[..2], &[], 1.0);
        assert_eq!((never.init_sets, never.worst_miss_run), (2, 0));
        assert_eq!(never.pck50, 0.0);
        assert!(never.mpjpe_mm.is_nan(), "no pose, no error of 0 mm");
        assert!(never.to_json()["mpjpe_mm"].is_null());
    }

    #[test]
    fn per_joint_errors_are_means_over_the_sets_with_a_pose() {
        let model = nominal_humanoid().unwrap();
        let with = |status, wrist_mm: f64| {
            let mut r = record(0, status, 0.0);
            let k = model.skeleton.joint_index("left_wrist").unwrap();
            r.errors.joint_mm[k] = wrist_mm;
            r.errors.offset_mm = [wrist_mm, 0.5 * wrist_mm, -wrist_mm];
            r
        };
        let frames = [
            with(PoseStatus::Lost, 1000.0),
            with(PoseStatus::Tracked, 30.0),
            with(PoseStatus::Degraded, 50.0),
        ];
        let by_joint = mpjpe_by_joint(&frames, &model);
        assert_eq!(by_joint.len(), model.skeleton.joints().len());
        let wrist = by_joint.iter().find(|(n, _)| n == "left_wrist").unwrap().1;
        assert!(
            (wrist - 40.0).abs() < 1e-12,
            "the LOST set left out: {wrist}"
        );
        let root = by_joint.iter().find(|(n, _)| n == "root").unwrap().1;
        assert_eq!(root, 0.0);
        // The whole body's offset too.
        let m = summarise(&frames, &[], 1.0);
        assert_eq!(m.offset_mm, [40.0, 20.0, -40.0]);
        assert!(summarise(&frames[..1], &[], 1.0).to_json()["offset_mm"][1].is_null());
        assert!(mpjpe_by_joint(&frames[..1], &model)[0].1.is_nan());
    }

    #[test]
    fn angle_errors_are_means_over_the_sets_with_a_pose() {
        use PoseStatus::{Lost, Predicted, Tracked};
        let with = |frame, status, knee: f64, elbow: f64, in_drop| {
            let mut r = record(frame, status, 10.0);
            r.errors.knee_deg = [knee, knee];
            r.errors.elbow_deg = [elbow, elbow];
            r.errors.joint_deg = knee + elbow;
            r.in_drop = in_drop;
            r
        };
        // An initialisation set (LOST, its rest pose 60° off), two fitted, a drop carried by
        // a prediction, then the track lost inside the drop.
        let frames = [
            with(0, Lost, 60.0, 90.0, false),
            with(1, Tracked, 2.0, 4.0, false),
            with(2, Tracked, 4.0, 6.0, false),
            with(3, Predicted, 6.0, 8.0, true),
            with(4, Lost, 50.0, 50.0, true),
        ];
        let m = summarise(&frames, &[(3, 4)], 1.0);
        assert!((m.knee_mae_deg - 4.0).abs() < 1e-12, "{}", m.knee_mae_deg);
        assert!((m.elbow_mae_deg - 6.0).abs() < 1e-12, "{}", m.elbow_mae_deg);
        assert!(
            (m.joint_mae_deg - 10.0).abs() < 1e-12,
            "{}",
            m.joint_mae_deg
        );
        assert_eq!(m.knee_mae_deg_drops, Some(6.0));
        assert_eq!(m.frames_lost, 2, "the LOST sets still count, as misses");
        let never = summarise(&frames[..1], &[], 1.0);
        assert!(never.knee_mae_deg.is_nan() && never.to_json()["knee_mae_deg"].is_null());
    }
}
