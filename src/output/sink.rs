//! The sink interface and the thread that runs one: [`Sink`] is one output medium (the pose
//! link, JSON lines, ...); [`PoseSink`] drains a bounded queue into it from its own thread,
//! sends Hello on every (re)connect and, with Status, once per second (so a listener that joins
//! late learns the layout), and keeps going through a
//! medium that vanishes and comes back (the sink reconnects; records meanwhile are counted
//! as dropped).

use crate::clock::SharedClock;
use firmware_host::{Hello, Message, PoseRecord, Status, MAX_CAMERAS};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Counters shared between the tracker and the output thread.
#[derive(Debug, Default)]
pub struct SinkStats {
    /// Records dropped because the queue was full (oldest first).
    pub queue_drops: AtomicU32,
    /// Records dropped while the port was unavailable.
    pub link_drops: AtomicU32,
    /// Records written.
    pub sent: AtomicU64,
    /// Times the port was (re)opened.
    pub connects: AtomicU32,
    /// Dropped frames per camera, set by the capture side, reported in Status.
    pub camera_drops: [AtomicU32; MAX_CAMERAS],
    /// Cameras of the rig (at most [`MAX_CAMERAS`]): Status reports this many entries of
    /// `camera_drops`, in rig order (0 for a source without cameras, such as `stream`).
    pub cameras: AtomicUsize,
    /// From a frame set's last frame reaching the pool to its pose bytes written, for records
    /// sent with [`PoseSink::send_timed`].
    pub latency: crate::latency::LatencyHistogram,
}

/// A queued message, with when its frame set's last frame arrived (monotonic µs).
struct Queued {
    msg: Message,
    arrived_us: Option<u64>,
}

/// One output medium, written from its own thread by [`PoseSink`]. A new kind of output is
/// one type implementing this (in its own file under `src/output/`) and one line in
/// [`super::open`].
pub trait Sink: Send {
    /// What this sink is, for people: `pose link /dev/ttyUSB0 at 921600 baud`.
    fn describe(&self) -> String;
    /// Makes sure the medium is usable; true when it is. Called before every write with the
    /// run's clock reading (microseconds), so a sink that lost its medium reconnects here (with
    /// its own backoff on that clock; it logs state changes itself).
    fn connect(&mut self, now_us: u64) -> bool;
    /// Writes one message; an error means the medium is gone (it will be reconnected).
    fn write(&mut self, msg: &Message) -> std::io::Result<()>;
    /// Flushes buffered output.
    fn flush(&mut self) {}
}

/// A running sink.
pub struct PoseSink {
    name: String,
    tx: crossbeam_channel::Sender<Queued>,
    // Kept to drop the oldest record when the queue is full.
    rx: crossbeam_channel::Receiver<Queued>,
    stats: Arc<SinkStats>,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl PoseSink {
    /// Starts the output thread for `sink` with a queue of `queue_len` records. `hello` is
    /// sent on every (re)connect; Status goes out every `status_period` of the host's clock.
    pub fn start(
        sink: Box<dyn Sink>,
        hello: Hello,
        queue_len: usize,
        status_period: Duration,
    ) -> Result<Self, crate::Error> {
        Self::start_with_priority(
            sink,
            hello,
            queue_len,
            status_period,
            0,
            &crate::clock::system_clock(),
        )
    }

    /// [`start`](Self::start) on the run's `clock`, with the output thread asking for
    /// SCHED_FIFO at `realtime_priority` (0: normal scheduling; a refusal is logged and the
    /// thread goes on at normal priority).
    pub fn start_with_priority(
        sink: Box<dyn Sink>,
        hello: Hello,
        queue_len: usize,
        status_period: Duration,
        realtime_priority: u8,
        clock: &SharedClock,
    ) -> Result<Self, crate::Error> {
        let (tx, rx) = crossbeam_channel::bounded(queue_len.max(1));
        let stats = Arc::new(SinkStats::default());
        let stop = Arc::new(AtomicBool::new(false));
        let name = sink.describe();
        let worker = Worker {
            rx: rx.clone(),
            stats: Arc::clone(&stats),
            stop: Arc::clone(&stop),
            hello,
            status_period_us: status_period.as_micros() as u64,
            writer: sink,
            clock: clock.clone(),
        };
        let handle = std::thread::Builder::new()
            .name("rigtrack-output".into())
            .spawn(move || {
                if realtime_priority > 0 {
                    if let Err(e) =
                        crate::pipeline::realtime::make_current_thread_realtime(realtime_priority)
                    {
                        tracing::debug!("output thread: {e}");
                    }
                }
                worker.run()
            })
            .map_err(|e| crate::Error::io("output thread", e))?;
        Ok(PoseSink {
            name,
            tx,
            rx,
            stats,
            stop,
            handle: Some(handle),
        })
    }

    /// Queues a pose. Never blocks: when the queue is full the oldest record is dropped
    /// and counted.
    pub fn send(&self, record: PoseRecord) {
        self.enqueue(Queued {
            msg: Message::Pose(record),
            arrived_us: None,
        });
    }

    /// Queues a pose whose frame set's last frame arrived at `arrived_us` (monotonic clock):
    /// the output thread records the latency to its bytes written in [`SinkStats::latency`].
    pub fn send_timed(&self, record: PoseRecord, arrived_us: u64) {
        self.enqueue(Queued {
            msg: Message::Pose(record),
            arrived_us: Some(arrived_us),
        });
    }

    fn enqueue(&self, queued: Queued) {
        let mut msg = queued;
        loop {
            match self.tx.try_send(msg) {
                Ok(()) => return,
                Err(crossbeam_channel::TrySendError::Full(m)) => {
                    if self.rx.try_recv().is_ok() {
                        self.stats.queue_drops.fetch_add(1, Ordering::Relaxed);
                    }
                    msg = m;
                }
                Err(crossbeam_channel::TrySendError::Disconnected(_)) => return,
            }
        }
    }

    /// What the sink writes to, for people.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The shared counters.
    pub fn stats(&self) -> &Arc<SinkStats> {
        &self.stats
    }

    /// Writes what is queued, then stops the thread.
    pub fn close(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for PoseSink {
    fn drop(&mut self) {
        self.shutdown();
    }
}

struct Worker {
    rx: crossbeam_channel::Receiver<Queued>,
    stats: Arc<SinkStats>,
    stop: Arc<AtomicBool>,
    hello: Hello,
    status_period_us: u64,
    writer: Box<dyn Sink>,
    clock: SharedClock,
}

impl Worker {
    fn run(mut self) {
        let started = self.clock.now_us();
        let mut connected = false;
        let mut next_status = started + self.status_period_us;
        loop {
            let now = self.clock.now_us();
            let up = self.writer.connect(now);
            if up && !connected {
                self.stats.connects.fetch_add(1, Ordering::Relaxed);
                connected = self
                    .writer
                    .write(&Message::Hello(self.hello.clone()))
                    .is_ok();
            } else if !up {
                connected = false;
            }
            // Shutting down with the link down: what is queued cannot be delivered; count it
            // and stop rather than retrying (a tracker must never hang on exit).
            if self.stop.load(Ordering::Acquire) && !connected {
                let left = self.rx.try_iter().count() as u32;
                self.stats.link_drops.fetch_add(left, Ordering::Relaxed);
                break;
            }
            if connected && now >= next_status {
                next_status = now + self.status_period_us;
                let status = self.status(started);
                // The Hello again first: a listener that joined late learns the layout.
                connected = self
                    .writer
                    .write(&Message::Hello(self.hello.clone()))
                    .is_ok()
                    && self.writer.write(&Message::Status(status)).is_ok();
            }
            match self.rx.recv_timeout(Duration::from_millis(20)) {
                Ok(queued) => {
                    let written = connected && self.writer.write(&queued.msg).is_ok();
                    if written {
                        self.stats.sent.fetch_add(1, Ordering::Relaxed);
                    } else {
                        connected = false;
                        self.stats.link_drops.fetch_add(1, Ordering::Relaxed);
                    }
                    if self.rx.is_empty() {
                        self.writer.flush();
                    }
                    if let (true, Some(arrived)) = (written, queued.arrived_us) {
                        let now = self.clock.now_us();
                        self.stats.latency.record(now.saturating_sub(arrived));
                    }
                }
                Err(_) => {
                    self.writer.flush();
                    if self.stop.load(Ordering::Acquire) && self.rx.is_empty() {
                        break;
                    }
                }
            }
        }
        self.writer.flush();
    }

    fn status(&self, started_us: u64) -> Status {
        let mut camera_drops = heapless::Vec::new();
        let cameras = self.stats.cameras.load(Ordering::Relaxed).min(MAX_CAMERAS);
        for c in &self.stats.camera_drops[..cameras] {
            let _ = camera_drops.push(c.load(Ordering::Relaxed));
        }
        Status {
            uptime_ms: self.clock.now_us().saturating_sub(started_us) / 1000,
            queue_drops: self.stats.queue_drops.load(Ordering::Relaxed),
            link_drops: self.stats.link_drops.load(Ordering::Relaxed),
            camera_drops,
        }
    }
}
