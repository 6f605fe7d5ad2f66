//! Capture threads: one per camera, each filling its own pool slots from its frame source and
//! handing them to the tracker thread over a bounded channel. A camera that times out, ends or
//! fails is reported as such and never blocks another camera's thread.

use super::pool::{FrameSlot, FreeList, SLOTS_PER_CAMERA};
use crate::capture::{CaptureError, FrameSource};
use crate::clock::SharedClock;
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};
use rig_config::Rig;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// What a capture thread reports.
#[derive(Debug)]
pub enum CaptureEvent {
    /// A frame in one of the camera's slots.
    Frame {
        /// Camera index in the rig.
        camera: usize,
        /// The filled slot.
        slot: FrameSlot,
    },
    /// The camera timed out (it stopped delivering); it may come back.
    Stalled {
        /// Camera index in the rig.
        camera: usize,
    },
    /// The camera's stream ended (a recording or simulated motion played out).
    Ended {
        /// Camera index in the rig.
        camera: usize,
    },
    /// The camera failed for good (unplugged, driver error): it is marked gone.
    Failed {
        /// Camera index in the rig.
        camera: usize,
        /// Why.
        error: CaptureError,
    },
}

/// How frames are paced into the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// The device paces itself (V4L2): frames are taken as they come.
    Device,
    /// Frames are released at their capture timestamps, sped up by the factor (1 = real
    /// time): simulated cameras and recordings played live.
    Timestamps(f64),
    /// As fast as the tracker takes them (recordings, benchmarks); no frame is skipped.
    Max,
}

/// Shared time base of the paced cameras: the run's clock, and the time on it that the
/// earliest capture timestamp maps to, so all cameras of a rig stay in step.
#[derive(Debug)]
pub struct PaceClock {
    clock: SharedClock,
    epoch_us: u64,
    base_ts_us: AtomicU64,
}

impl PaceClock {
    /// A time base on `clock` whose first frame is due `lead` from now.
    pub fn new(lead: Duration, clock: SharedClock) -> Self {
        PaceClock {
            epoch_us: clock.now_us() + lead.as_micros() as u64,
            clock,
            base_ts_us: AtomicU64::new(u64::MAX),
        }
    }

    /// Now on the run's clock, microseconds.
    pub fn now_us(&self) -> u64 {
        self.clock.now_us()
    }

    /// Waits until `due_us` on the run's clock, or a stop request.
    fn sleep_until(&self, due_us: u64, stop: &AtomicBool) {
        loop {
            let now = self.clock.now_us();
            if now >= due_us || stop.load(Ordering::Relaxed) {
                return;
            }
            // Short naps, so a stop request is seen within 50 ms even in a slow replay.
            self.clock.sleep_until_us(due_us.min(now + 50_000));
        }
    }

    /// The monotonic time at which a frame stamped `ts_us` is due at `factor` × real time.
    fn due_us(&self, ts_us: u64, factor: f64) -> u64 {
        let base = self
            .base_ts_us
            .fetch_min(ts_us, Ordering::AcqRel)
            .min(ts_us);
        self.epoch_us + ((ts_us - base) as f64 / factor) as u64
    }
}

/// How a frame set's capture timestamp becomes a time on the run's clock, so the capture and
/// emit times a pose record carries are on one clock whatever the source.
#[derive(Debug, Clone)]
pub enum CaptureClock {
    /// The cameras stamp their frames on CLOCK_MONOTONIC, the run's clock (V4L2): the stamp
    /// is the capture time.
    Stamped,
    /// Simulated or replayed cameras released at their timestamps: a frame stamped `ts` was
    /// captured (released) when it was due, [`PaceClock`]'s mapping of `ts`.
    Due(Arc<PaceClock>, f64),
    /// Frames taken as fast as they come (a replay at full speed): their stamps are the
    /// recording's, so the capture time is when the frame set's last frame arrived.
    Arrival,
}

impl CaptureClock {
    /// The capture time on the run's clock of a frame set stamped `stamp_us` whose last frame
    /// arrived at `arrived_us` (`None`: a set that never came and is predicted), given the
    /// clock's reading `now_us`, microseconds.
    pub fn capture_us(&self, stamp_us: u64, arrived_us: Option<u64>, now_us: u64) -> u64 {
        match self {
            CaptureClock::Stamped => stamp_us,
            CaptureClock::Due(clock, factor) => clock.due_us(stamp_us, *factor).min(now_us),
            CaptureClock::Arrival => arrived_us.unwrap_or(now_us).min(now_us),
        }
    }
}

/// Everything a capture thread needs.
pub struct CaptureThread {
    /// Camera index in the rig.
    pub camera: usize,
    /// The camera's frame source.
    pub source: Box<dyn FrameSource>,
    /// The camera's slots.
    pub free: FreeList,
    /// Where frames and state changes go.
    pub events: Sender<CaptureEvent>,
    /// How frames are paced.
    pub pace: Pace,
    /// The shared time base for [`Pace::Timestamps`].
    pub clock: Arc<PaceClock>,
    /// The camera's nominal frame period, microseconds (the retry interval of a stalled
    /// simulated camera).
    pub period_us: u64,
    /// Set to stop.
    pub stop: Arc<AtomicBool>,
    /// The tracking threads' SCHED_FIFO priority; 0: normal scheduling for this thread too.
    /// A V4L2 camera's thread asks for one above it, so a frame is taken off the driver as soon
    /// as it is ready. A simulated or replayed camera's thread, which stands in for the
    /// camera's own hardware, asks for one below it when paced in real time: other programs on
    /// the machine do not delay its frames, and tracking still comes first.
    pub realtime_priority: u8,
}

/// How long before a paced frame is due its capture thread starts making it, microseconds.
const PREPARE_LEAD_US: u64 = 4_000;

impl CaptureThread {
    /// Starts the thread; it returns the source when it stops (so devices are released by
    /// whoever joins it).
    pub fn spawn(self) -> Result<JoinHandle<Box<dyn FrameSource>>, crate::Error> {
        let name = format!("rigtrack-capture-{}", self.source.camera_id());
        std::thread::Builder::new()
            .name(name)
            .spawn(move || self.run())
            .map_err(|e| crate::Error::io("capture thread", e))
    }

    fn run(mut self) -> Box<dyn FrameSource> {
        // As fast as it goes (`Pace::Max`) a camera has no time to keep: normal priority.
        let priority = match self.pace {
            Pace::Device => self.realtime_priority.saturating_add(1).min(99),
            Pace::Timestamps(_) => self.realtime_priority.saturating_sub(1),
            Pace::Max => 0,
        };
        if self.realtime_priority > 0 && priority > 0 {
            if let Err(e) = super::realtime::make_current_thread_realtime(priority) {
                tracing::debug!("capture thread of camera {}: {e}", self.camera);
            }
        }
        let c = self.camera;
        let mut stalled = false;
        let mut last_ts: Option<u64> = None;
        while !self.stop.load(Ordering::Relaxed) {
            let mut slot = match self.free.take.recv_timeout(Duration::from_millis(50)) {
                Ok(s) => s,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => break,
            };
            // A simulated or replayed frame costs CPU to make (rendering, decoding), which a
            // real camera spends in its own hardware: make it just before it is due rather
            // than right after the last one, so it does not compete with tracking that one.
            if let (Pace::Timestamps(factor), Some(ts)) = (self.pace, last_ts) {
                let due = self.clock.due_us(ts + self.period_us, factor);
                self.clock
                    .sleep_until(due.saturating_sub(PREPARE_LEAD_US), &self.stop);
            }
            match self.source.next_frame(&mut slot.buf) {
                Ok(meta) => {
                    let made_us = self.clock.now_us();
                    // A paced frame arrives when it is due, or when it is ready if making it
                    // took longer; not when this thread next gets a core, so waiting behind
                    // the tracking threads counts as latency.
                    slot.arrived_us = match self.pace {
                        Pace::Timestamps(factor) => {
                            let due = self.clock.due_us(meta.timestamp_us, factor);
                            self.clock.sleep_until(due, &self.stop);
                            due.max(made_us)
                        }
                        Pace::Device | Pace::Max => made_us,
                    };
                    last_ts = Some(meta.timestamp_us);
                    slot.meta = meta;
                    stalled = false;
                    if self
                        .events
                        .send(CaptureEvent::Frame { camera: c, slot })
                        .is_err()
                    {
                        break;
                    }
                }
                Err(CaptureError::Timeout { .. }) => {
                    self.free.put(slot);
                    if !stalled {
                        stalled = true;
                        if self
                            .events
                            .send(CaptureEvent::Stalled { camera: c })
                            .is_err()
                        {
                            break;
                        }
                    }
                    // A device waited its own timeout; a simulated or replayed camera answers
                    // at once, so it waits a frame period before asking again.
                    if self.pace != Pace::Device {
                        std::thread::sleep(Duration::from_micros(self.period_us.max(1000)));
                    }
                }
                Err(CaptureError::EndOfStream { .. }) => {
                    self.free.put(slot);
                    let _ = self.events.send(CaptureEvent::Ended { camera: c });
                    break;
                }
                Err(error) => {
                    self.free.put(slot);
                    let _ = self.events.send(CaptureEvent::Failed { camera: c, error });
                    break;
                }
            }
        }
        self.source
    }
}

/// A rig's running capture threads.
pub struct Cameras {
    /// Frames and state changes from every camera.
    pub events: Receiver<CaptureEvent>,
    /// Each camera's free list (for the synchronizer, which returns slots to them).
    pub free: Vec<FreeList>,
    /// Camera ids, in rig order.
    pub ids: Vec<String>,
    /// How the frame sets' stamps map onto the run's clock.
    pub capture_clock: CaptureClock,
    handles: Vec<JoinHandle<Box<dyn FrameSource>>>,
    stop: Arc<AtomicBool>,
}

impl Cameras {
    /// Starts every source's stream back to back (so free-running cameras tick together),
    /// then one capture thread per camera. V4L2 cameras pace themselves; the others are paced
    /// by `pace` on `clock`, which also stamps every frame's arrival. `realtime_priority`:
    /// see [`CaptureThread::realtime_priority`].
    pub fn start(
        rig: &Rig,
        mut sources: Vec<Box<dyn FrameSource>>,
        pace: Pace,
        realtime_priority: u8,
        clock: SharedClock,
    ) -> Result<Self, crate::Error> {
        for s in sources.iter_mut() {
            s.start()?;
        }
        let n = sources.len();
        let ids = sources.iter().map(|s| s.camera_id().to_string()).collect();
        let free: Vec<FreeList> = sources
            .iter()
            .map(|s| FreeList::new(SLOTS_PER_CAMERA, s.format().frame_bytes()))
            .collect();
        let (tx, events) = crossbeam_channel::bounded(n * (SLOTS_PER_CAMERA + 4));
        let clock = Arc::new(PaceClock::new(Duration::from_millis(50), clock));
        let stop = Arc::new(AtomicBool::new(false));
        let any_device = rig
            .cameras
            .iter()
            .any(|c| matches!(c.source, rig_config::CameraSource::V4l2(_)));
        // A rig with a V4L2 camera synchronises on the device stamps (CLOCK_MONOTONIC).
        let capture_clock = match pace {
            _ if any_device => CaptureClock::Stamped,
            Pace::Device => CaptureClock::Stamped,
            Pace::Timestamps(factor) => CaptureClock::Due(Arc::clone(&clock), factor),
            Pace::Max => CaptureClock::Arrival,
        };
        let mut handles = Vec::with_capacity(n);
        for (camera, (source, free)) in sources.into_iter().zip(free.iter().cloned()).enumerate() {
            let cam = rig.cameras.get(camera);
            let device = cam.is_some_and(|c| matches!(c.source, rig_config::CameraSource::V4l2(_)));
            let fps = cam.map_or(rig.max_fps(), |c| c.fps).max(1.0);
            let thread = CaptureThread {
                camera,
                source,
                free,
                events: tx.clone(),
                pace: if device { Pace::Device } else { pace },
                clock: Arc::clone(&clock),
                period_us: (1e6 / fps) as u64,
                stop: Arc::clone(&stop),
                realtime_priority,
            };
            handles.push(thread.spawn()?);
        }
        Ok(Cameras {
            events,
            free,
            ids,
            capture_clock,
            handles,
            stop,
        })
    }

    /// Stops the capture threads and joins them; the sources they return are dropped here,
    /// which releases the devices.
    pub fn stop(self) {
        self.stop.store(true, Ordering::Relaxed);
        drop(self.events);
        for h in self.handles {
            let _ = h.join();
        }
    }
}
