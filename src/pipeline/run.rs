//! The real-time loop: capture threads fill the frame pool, the tracker thread groups frames
//! into sets, tracks the newest complete set and hands the pose to the output thread. All
//! memory is sized here, before the first frame; nothing allocates per frame set.

use super::capture::{Cameras, CaptureClock, CaptureEvent, Pace};
use super::frame_log::FrameLog;
use super::realtime::{make_current_thread_realtime, RealtimeOutcome};
use super::step::FrameSetStep;
use super::summary::{CameraSummary, RunSummary, StatusCounts};
use super::sync::{Availability, Synchronizer};
use crate::body::Pose;
use crate::capture::FrameSource;
use crate::clock::{system_clock, SharedClock};
use crate::latency::LatencyHistogram;
use crate::output::{hello_for, pose_record, Outputs, PoseInfo};
use crate::segment::FrameIn;
use crate::Error;
use crossbeam_channel::RecvTimeoutError;
use firmware_host::{PoseStatus, MAX_CAMERAS};
use rig_config::{OutputSink, Rig};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Poses kept for `--record-bvh` at most: 30 minutes at 60 fps (about 40 MB, reserved at
/// start-up; the recording stops there with a warning).
pub const MAX_RECORDED_POSES: usize = 108_000;

/// Called after every tracked frame set with the count so far (tests arm an allocation
/// counter from it).
pub type FrameSetHook = Box<dyn FnMut(u64) + Send>;

/// How to run.
pub struct RunOptions {
    /// Stop after this many frame sets (tracked or predicted; the background-learning ones
    /// not counted). `None`: until the sources end or a stop is requested.
    pub frames: Option<u64>,
    /// How simulated and replayed cameras are paced (V4L2 cameras pace themselves).
    pub pace: Pace,
    /// Where the poses go: every sink gets every pose, each from its own thread and queue.
    pub outputs: Vec<OutputSink>,
    /// Write the tracked motion as BVH here at the end.
    pub record_bvh: Option<PathBuf>,
    /// Write the tracked joint centres and virtual markers as C3D here at the end.
    pub record_c3d: Option<PathBuf>,
    /// Write the same as OpenSim's TRC text here at the end.
    pub record_trc: Option<PathBuf>,
    /// Draw a live status line on standard error.
    pub status_line: bool,
    /// Use the motion-database prior (the rig's `prior.motions` and the built-in gait).
    pub prior: bool,
    /// Set from outside (SIGINT, SIGTERM) to stop cleanly.
    pub stop: Arc<AtomicBool>,
    /// Called after every frame set.
    pub on_frame_set: Option<FrameSetHook>,
    /// Write a CSV row per pose record here: its seq, capture time, status and each view's
    /// frame CRC-32 ([`FrameLog`]).
    pub frame_log: Option<PathBuf>,
    /// Load each camera's background from `DIR/<camera>.rtbg` (as `rigtrack segment
    /// --save-background` writes it) instead of learning it from the first frame sets.
    pub background_dir: Option<PathBuf>,
    /// Time for one frame set's tracking ([`Tracker::set_budget`](crate::track::tracker::Tracker::set_budget)) when paced in real time:
    /// the rig's `tracker.budget_ms` (default half a frame period); `None`: no limit. A replay
    /// at `Pace::Max` takes every frame set as fast as it goes and has no budget.
    pub budget: Option<Duration>,
    /// SCHED_FIFO priority asked for the tracking and output threads (the rig's
    /// `tracker.realtime_priority`); 0: normal scheduling.
    pub realtime_priority: u8,
    /// The run's time: capture pacing and arrival stamps, the synchroniser's deadlines, the
    /// tracker's budget, the sinks' Status period and latency ([`system_clock`] unless a test
    /// or replay puts another in).
    pub clock: SharedClock,
}

impl RunOptions {
    /// True when the run keeps its poses for a file written at the end (BVH, C3D, TRC).
    fn records(&self) -> bool {
        self.record_bvh.is_some() || self.record_c3d.is_some() || self.record_trc.is_some()
    }

    /// Real-time pacing, the rig's output, prior on, no status line.
    pub fn new(rig: &Rig) -> Self {
        RunOptions {
            frames: None,
            pace: Pace::Timestamps(1.0),
            outputs: rig.outputs.clone(),
            record_bvh: None,
            record_c3d: None,
            record_trc: None,
            status_line: false,
            prior: true,
            stop: Arc::new(AtomicBool::new(false)),
            on_frame_set: None,
            frame_log: None,
            background_dir: None,
            budget: rig.tracker.budget(),
            realtime_priority: rig.tracker.realtime_priority,
            clock: system_clock(),
        }
    }
}

/// Runs the loop on `sources` (one per rig camera, in rig order) until they end, `frames`
/// frame sets are done, or a stop is requested; returns the run's summary.
pub fn run(
    rig: &Rig,
    sources: Vec<Box<dyn FrameSource>>,
    mut options: RunOptions,
) -> Result<RunSummary, Error> {
    let n = sources.len();
    if n == 0 || n > MAX_CAMERAS {
        return Err(Error::Unsupported(format!(
            "a run needs 1 to {MAX_CAMERAS} cameras; this rig has {n}"
        )));
    }
    let mut step = FrameSetStep::new(rig)?;
    if let Some(dir) = &options.background_dir {
        step.load_backgrounds(rig, dir)?;
    }
    // The prior's search runs after the pose is handed to the output, off the latency path.
    step.tracker_mut().set_defer_prior(true);
    step.tracker_mut().set_clock(options.clock.clone());
    if options.prior {
        let db = crate::prior::rig_database(rig, step.tracker().model(), None, true)?;
        step.tracker_mut()
            .set_prior(Some(crate::prior::MotionPrior::new(db, rig.prior.weight)));
    }
    // V4L2 cameras keep their own rate whatever the replay speed, so a rig with any is live.
    let live = options.pace != Pace::Max
        || rig
            .cameras
            .iter()
            .any(|c| matches!(c.source, rig_config::CameraSource::V4l2(_)));
    // Real-time priority serves a deadline; as fast as it goes there is none, and the
    // capture threads need the cores as much as the tracker.
    let realtime_priority = if live { options.realtime_priority } else { 0 };
    let rate = rig.max_fps();
    let sinks = Outputs::start(
        &options.outputs,
        &step.tracker().model().skeleton,
        &hello_for(&step.tracker().model().skeleton, rate),
        rig.cameras.len(),
        Duration::from_secs(1),
        realtime_priority,
        &options.clock,
    )?;
    let mut sources = sources;
    let replayed = rig
        .cameras
        .iter()
        .any(|c| matches!(c.source, rig_config::CameraSource::Replay(_)));
    preload(&mut sources, options.status_line && replayed)?;
    let period_us = (1e6 / rate.max(1.0)) as u64;
    // Live, a frame set has its time budget; as fast as it goes, every set is tracked fully.
    let budget = options.budget.filter(|_| live);
    step.tracker_mut().set_budget(budget);
    // Live: a set waits at most the tolerance plus half a frame period for a late camera.
    let wait_us = live.then(|| u64::from(rig.sync.tolerance_us) + period_us / 2);
    let frame_log = match &options.frame_log {
        Some(path) => {
            let ids: Vec<String> = rig.cameras.iter().map(|c| c.id.clone()).collect();
            Some(FrameLog::create(path, &ids)?)
        }
        None => None,
    };
    let clock = options.clock.clone();
    let cameras = Cameras::start(rig, sources, options.pace, realtime_priority, clock.clone())?;
    let mut sync = Synchronizer::new(
        cameras.free.clone(),
        u64::from(rig.sync.tolerance_us),
        wait_us,
    );
    let mut state = LoopState {
        recorded: if options.records() {
            Vec::with_capacity(MAX_RECORDED_POSES)
        } else {
            Vec::new()
        },
        counts: StatusCounts::default(),
        local_latency: LatencyHistogram::new(),
        track_time: LatencyHistogram::new(),
        gone: [false; MAX_CAMERAS],
        seq: 0,
        processed: 0,
        status: String::with_capacity(512),
        output: crate::output::describe_all(&options.outputs),
        learn_frames: rig.segmentation.learn_frames,
        frame_log,
        budget_cuts: 0,
        superseded: 0,
    };
    // Two threads: the tracker's own and one that takes half of each frame set's views
    // (rayon's join), both started here and kept for the whole run.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .thread_name(|i| format!("rigtrack-track-{i}"))
        .build()
        .map_err(|e| Error::Unsupported(format!("cannot start the tracking threads: {e}")))?;
    let realtime = if live {
        ask_for_realtime(&pool, realtime_priority)
    } else {
        RealtimeOutcome::NotLive
    };
    if let RealtimeOutcome::Refused(e) = &realtime {
        tracing::warn!("{e}");
    }
    let started_us = clock.now_us();
    let result = pool.install(|| {
        track_loop(
            &mut step,
            &mut sync,
            &cameras,
            &sinks,
            &mut options,
            &mut state,
            live,
            rig.sync.max_missing,
            period_us,
        )
    });
    let ended_us = clock.now_us();
    // Shut down: stop the cameras (their threads return the sources, which releases devices),
    // then flush the output.
    let ids = cameras.ids.clone();
    cameras.stop();
    if options.status_line {
        eprintln!();
    }
    // The latency reported is the first sink's (to its bytes written), or to the hand-over
    // when nothing is written.
    let latency = sinks
        .sinks()
        .first()
        .map_or(&state.local_latency, |s| &s.stats().latency);
    let (sent, dropped) = sinks.totals();
    let cameras = ids
        .iter()
        .enumerate()
        .map(|(c, id)| CameraSummary {
            id: id.clone(),
            counters: sync.counters(c),
            gone: state.gone[c],
        })
        .collect();
    let elapsed_s = (ended_us.saturating_sub(started_us)) as f64 / 1e6;
    let summary = RunSummary {
        frame_sets: state.processed,
        duration_s: elapsed_s,
        fps: if elapsed_s > 0.0 {
            state.processed as f64 / elapsed_s
        } else {
            0.0
        },
        latency_ms_p50: latency.quantile_ms(0.5),
        latency_ms_p99: latency.quantile_ms(0.99),
        latency_ms_max: latency.max_us() as f64 / 1000.0,
        track_ms_p50: state.track_time.quantile_ms(0.5),
        track_ms_p99: state.track_time.quantile_ms(0.99),
        budget_ms: budget.map_or(0.0, |b| b.as_secs_f64() * 1e3),
        budget_cuts: state.budget_cuts,
        superseded: state.superseded,
        counts: state.counts,
        cameras,
        skips: sync.skipped(),
        poses_sent: sent,
        poses_dropped: dropped,
        realtime_priority: realtime.priority(),
        scheduling: realtime.describe(),
    };
    sinks.close();
    result?;
    if let Some(log) = state.frame_log.take() {
        log.finish()?;
    }
    let model = step.tracker().model();
    if options.record_c3d.is_some() || options.record_trc.is_some() {
        let markers = crate::export::MarkerFrames::of(model, rate, &state.recorded);
        if let Some(path) = &options.record_c3d {
            crate::export::c3d::write_c3d(path, &markers)?;
        }
        if let Some(path) = &options.record_trc {
            crate::export::trc::write_trc(path, &markers)?;
        }
    }
    if let Some(path) = &options.record_bvh {
        let poses = state.recorded.iter().map(|(p, _)| *p).collect();
        let motion = crate::motion::Motion::new(1.0 / rate, poses);
        let text = crate::motion::bvh::write_bvh(&motion, model, 0.01);
        std::fs::write(path, text).map_err(|e| Error::io(path, e))?;
    }
    Ok(summary)
}

/// Asks for SCHED_FIFO at `priority` on every thread of the tracking pool (0: asks nothing).
fn ask_for_realtime(pool: &rayon::ThreadPool, priority: u8) -> RealtimeOutcome {
    if priority == 0 {
        return RealtimeOutcome::Off;
    }
    let results = pool.broadcast(|_| make_current_thread_realtime(priority));
    match results.into_iter().find_map(Result::err) {
        Some(e) => RealtimeOutcome::Refused(e),
        None => RealtimeOutcome::Granted(priority),
    }
}

/// Recordings are decoded into memory up to this many bytes in all (about 830 frame sets of
/// four 640×480 YUYV cameras), so replay costs a copy per frame instead of a PNG decode.
pub const PRELOAD_BUDGET_BYTES: usize = 2 << 30;

/// Reads what fits of each source into memory before the run (replayed cameras only).
fn preload(sources: &mut [Box<dyn FrameSource>], progress: bool) -> Result<(), Error> {
    let bar = if progress {
        indicatif::ProgressBar::new(sources.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_message("reading recordings into memory");
    let mut budget = PRELOAD_BUDGET_BYTES;
    let mut total = 0;
    for source in sources.iter_mut() {
        let used = source.preload(budget)?;
        budget -= used.min(budget);
        total += used;
        bar.inc(1);
    }
    bar.finish_and_clear();
    if total > 0 {
        tracing::info!("recordings preloaded: {} MB in memory", total >> 20);
    }
    Ok(())
}

/// What the loop accumulates.
struct LoopState {
    /// The poses tracked, with their status, for the files written at the end.
    recorded: Vec<(Pose, PoseStatus)>,
    counts: StatusCounts,
    /// Latency when there is no output thread (output `none`): to the hand-over.
    local_latency: LatencyHistogram,
    /// Segmentation and tracking time per frame set.
    track_time: LatencyHistogram,
    gone: [bool; MAX_CAMERAS],
    seq: u32,
    processed: u64,
    /// The status line, reused.
    status: String,
    /// Where the poses go, for the status line.
    output: String,
    /// Frame sets the background model learns from (the rig's `segmentation.learn_frames`).
    learn_frames: u32,
    /// `--frame-log`, when asked for.
    frame_log: Option<FrameLog>,
    /// Frame sets whose ICP the time budget cut short.
    budget_cuts: u64,
    /// Frame sets that came after the drop timer had predicted a stand-in for their slot.
    superseded: u64,
}

/// The tracker thread's view of the run.
struct Loop<'a> {
    step: &'a mut FrameSetStep,
    sync: &'a mut Synchronizer,
    sinks: &'a Outputs,
    options: &'a mut RunOptions,
    state: &'a mut LoopState,
    cameras: usize,
    max_missing: usize,
    period_us: u64,
    /// Capture timestamp of the last frame set tracked or predicted.
    last_ts: Option<u64>,
    /// When the last frame arrived from any camera, or the last prediction stood in for a
    /// frame set (the run's clock, µs): the silence the drop timer measures.
    last_wall: u64,
    /// The run's clock.
    clock: SharedClock,
    /// How frame-set stamps map onto the run's clock (the records' capture times).
    capture_clock: CaptureClock,
}

/// No more frame sets than this are predicted for one gap (a camera clock jump must not
/// flood the output).
const MAX_PREDICTED_FILL: u64 = 120;

impl Loop<'_> {
    /// Tracks `views` (or predicts when too few are usable) for the frame set stamped
    /// `anchor_us`, and hands the pose to the output. `arrived_us` is when its last frame
    /// arrived (`None` for a frame set that never came). True when the run has done its frames.
    fn track_one(
        &mut self,
        views: &[Option<FrameIn<'_>>],
        anchor_us: u64,
        arrived_us: Option<u64>,
    ) -> bool {
        let n = self.cameras;
        let state = &mut *self.state;
        let t0 = self.clock.now_us();
        let stepped = self.step.step(&views[..n]);
        let out = stepped.track;
        let ready = !stepped.learning;
        state
            .track_time
            .record(self.clock.now_us().saturating_sub(t0));
        self.last_ts = Some(anchor_us);
        // A predicted set stands in for one that would have arrived a period after the last.
        if arrived_us.is_none() {
            self.last_wall += self.period_us;
        }
        if !ready {
            state.counts.learning += 1;
            if let Some(log) = state.frame_log.as_mut() {
                log.learning_row(anchor_us, &views[..n]);
            }
            return false;
        }
        state.processed += 1;
        state.counts.add(out.status);
        state.budget_cuts += u64::from(out.budget_cut);
        let emit_us = self.clock.now_us();
        let info = PoseInfo {
            seq: state.seq,
            capture_us: self
                .capture_clock
                .capture_us(anchor_us, arrived_us, emit_us),
            emit_us,
            status: out.status,
            views_used: out.views_used.min(u8::MAX as usize) as u8,
            icp_iterations: out.iterations.min(u32::from(u8::MAX)) as u8,
            residual: out.rms_px as f32,
        };
        state.seq = state.seq.wrapping_add(1);
        if let Some(log) = state.frame_log.as_mut() {
            log.row(info.seq, anchor_us, out.status, &views[..n]);
        }
        let record = pose_record(&out.pose, &info);
        if self.sinks.is_empty() {
            if let Some(a) = arrived_us {
                state
                    .local_latency
                    .record(self.clock.now_us().saturating_sub(a));
            }
        } else {
            for c in 0..n {
                self.sinks
                    .set_camera_drops(c, self.sync.counters(c).drops as u32);
            }
            self.sinks.send(&record, arrived_us);
        }
        self.step.tracker_mut().settle();
        if self.options.records() && state.recorded.len() < state.recorded.capacity() {
            state.recorded.push((out.pose, out.status));
        }
        if let Some(hook) = self.options.on_frame_set.as_mut() {
            hook(state.processed);
        }
        self.options.frames.is_some_and(|f| state.processed >= f)
    }

    /// True when a frame set stamped `anchor_us` is not at least half a period after the
    /// last pose's slot: its slot has a pose already (the drop timer's stand-in, when its
    /// frames came late).
    fn superseded(&self, anchor_us: u64) -> bool {
        self.last_ts
            .is_some_and(|last| anchor_us < last.saturating_add(self.period_us / 2))
    }

    /// A frame set that never came (every camera dropped it): the prediction carries the
    /// track, flagged PREDICTED. True when the run has done its frames.
    fn predict_missing(&mut self, anchor_us: u64) -> bool {
        let none: [Option<FrameIn<'_>>; MAX_CAMERAS] = [None; MAX_CAMERAS];
        self.track_one(&none, anchor_us, None)
    }

    /// Predicts the frame sets between the last one and a set stamped `anchor_us`. True when
    /// the run has done its frames.
    fn fill_gap(&mut self, anchor_us: u64) -> bool {
        let Some(last) = self.last_ts else {
            return false;
        };
        let p = self.period_us.max(1);
        let gap = (anchor_us.saturating_sub(last) + p / 2) / p;
        for k in 1..gap.min(MAX_PREDICTED_FILL) {
            if self.predict_missing(last + k * p) {
                return true;
            }
        }
        false
    }
}

#[allow(clippy::too_many_arguments)]
fn track_loop(
    step: &mut FrameSetStep,
    sync: &mut Synchronizer,
    cameras: &Cameras,
    sinks: &Outputs,
    options: &mut RunOptions,
    state: &mut LoopState,
    live: bool,
    max_missing: usize,
    period_us: u64,
) -> Result<(), Error> {
    let (events, ids) = (&cameras.events, cameras.ids.as_slice());
    let n = ids.len();
    let clock = options.clock.clone();
    let mut next_status_us = clock.now_us() + 250_000;
    let mut last_status = (clock.now_us(), 0u64);
    let mut fatal: Option<Error> = None;
    let mut lp = Loop {
        step,
        sync,
        sinks,
        options,
        state,
        cameras: n,
        max_missing,
        period_us,
        last_ts: None,
        last_wall: clock.now_us(),
        clock: clock.clone(),
        capture_clock: cameras.capture_clock.clone(),
    };
    loop {
        if lp.options.stop.load(Ordering::Relaxed) {
            break;
        }
        let now = clock.now_us();
        let timeout_us = lp
            .sync
            .next_deadline_us()
            .map_or(period_us / 2, |d| d.saturating_sub(now))
            .clamp(200, 20_000);
        let mut disconnected = false;
        let mut newest_arrival = None;
        match events.recv_timeout(Duration::from_micros(timeout_us)) {
            Ok(ev) => newest_arrival = handle(lp.sync, ev, lp.state, &mut fatal, ids),
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => disconnected = true,
        }
        while let Ok(ev) = events.try_recv() {
            newest_arrival = handle(lp.sync, ev, lp.state, &mut fatal, ids).or(newest_arrival);
        }
        // Frames still coming in: the cameras are alive, nothing needs predicting.
        if let Some(a) = newest_arrival {
            lp.last_wall = lp.last_wall.max(a);
        }
        if disconnected {
            for c in 0..n {
                if lp.sync.availability(c) != Availability::Gone {
                    lp.sync.ended(c);
                }
            }
        }
        while let Some(set) = lp.sync.next(clock.now_us(), live) {
            // Late frames for a slot the drop timer has already given a stand-in: one pose
            // per slot, and capture stamps that only rise.
            if lp.superseded(set.anchor_us) {
                lp.state.superseded += 1;
                lp.sync.release(set);
                continue;
            }
            let mut views = set.views();
            // More cameras missing than the rig allows: a dropped set, the prior carries it.
            if set.missing(n) > lp.max_missing {
                views.fill(None);
            }
            // Replayed at full speed, frame sets every camera dropped are predicted in order;
            // live, the timer below has predicted them already.
            let done = (!live && lp.fill_gap(set.anchor_us))
                || lp.track_one(&views, set.anchor_us, Some(set.last_arrival_us));
            lp.sync.release(set);
            if done {
                return Ok(());
            }
            if live {
                break;
            }
        }
        // Live: no frame set for one and a half periods while tracking (every camera dropped
        // it, or all stalled): the prediction carries the track at the camera rate.
        let now = clock.now_us();
        if let (true, Some(last)) = (live, lp.last_ts) {
            // (Frames waiting in the channel, say after a long initialisation, are no silence.)
            if now > lp.last_wall + period_us * 3 / 2 && events.is_empty() {
                if lp.state.processed > 0
                    && !lp.sync.finished()
                    && lp.predict_missing(last + period_us)
                {
                    return Ok(());
                }
                // At most one prediction a period, however long the silence.
                lp.last_wall = lp.last_wall.max(now.saturating_sub(period_us));
            }
        }
        if lp.options.status_line && now >= next_status_us {
            next_status_us = now + 1_000_000;
            let fps = (lp.state.processed - last_status.1) as f64
                / ((now - last_status.0).max(1) as f64 / 1e6);
            last_status = (now, lp.state.processed);
            draw_status(lp.state, lp.sinks, lp.sync, n, fps);
        }
        if lp.sync.finished() {
            break;
        }
    }
    match fatal {
        Some(e) if lp.state.gone[..n].iter().all(|&g| g) => Err(e),
        _ => Ok(()),
    }
}

fn handle(
    sync: &mut Synchronizer,
    ev: CaptureEvent,
    state: &mut LoopState,
    fatal: &mut Option<Error>,
    ids: &[String],
) -> Option<u64> {
    match ev {
        CaptureEvent::Frame { camera, slot } => {
            let arrived = slot.arrived_us;
            sync.frame(camera, slot);
            return Some(arrived);
        }
        CaptureEvent::Stalled { camera } => {
            tracing::warn!(
                "camera {}: no frame within the timeout; going on without it",
                ids[camera]
            );
            sync.stalled(camera);
        }
        CaptureEvent::Ended { camera } => sync.ended(camera),
        CaptureEvent::Failed { camera, error } => {
            tracing::error!(
                "camera {} is gone: {error}; going on without it",
                ids[camera]
            );
            state.gone[camera] = true;
            sync.gone(camera);
            *fatal = Some(Error::Capture(error));
        }
    }
    None
}

fn draw_status(state: &mut LoopState, sinks: &Outputs, sync: &Synchronizer, n: usize, fps: f64) {
    let latency = sinks
        .sinks()
        .first()
        .map_or(&state.local_latency, |s| &s.stats().latency);
    let c = &state.counts;
    let line = &mut state.status;
    line.clear();
    if state.processed == 0 {
        // Nothing tracked yet: say so, so that the room is kept empty while the background is
        // learned.
        let _ = write!(
            line,
            "\rlearning the background: {} of {} frame sets (keep the capture volume empty)  ",
            c.learning, state.learn_frames
        );
        let mut err = std::io::stderr().lock();
        let _ = err.write_all(line.as_bytes());
        let _ = err.flush();
        return;
    }
    let _ = write!(
        line,
        "\r{:>6} sets  {:5.1} fps  latency p50 {:4.1} ms p99 {:4.1} ms  tracked {} degraded {} predicted {} lost {}  drops",
        state.processed,
        fps,
        latency.quantile_ms(0.5),
        latency.quantile_ms(0.99),
        c.tracked,
        c.degraded,
        c.predicted,
        c.lost
    );
    for cam in 0..n {
        let _ = write!(line, " {}", sync.counters(cam).drops);
    }
    let _ = write!(
        line,
        "  skips {}  poses -> {}  ",
        sync.skipped(),
        state.output
    );
    let mut err = std::io::stderr().lock();
    let _ = err.write_all(line.as_bytes());
    let _ = err.flush();
}
