//! The output thread: drains a bounded queue into a serial port (the binary pose link) or a
//! JSON-lines file/stdout, sends Hello on every (re)connect and Status once per second, and
//! survives a serial port that vanishes and comes back (retry with backoff, one log line per
//! state change).

use firmware_host::json::write_json;
use firmware_host::{encode_frame, Hello, Message, PoseRecord, Status, MAX_CAMERAS, MAX_FRAME_LEN};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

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
    /// From a frame set's last frame reaching the pool to its pose bytes written, for records
    /// sent with [`PoseSink::send_timed`].
    pub latency: crate::latency::LatencyHistogram,
}

/// A queued message, with when its frame set's last frame arrived (monotonic µs).
struct Queued {
    msg: Message,
    arrived_us: Option<u64>,
}

/// Where the output thread writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SinkTarget {
    /// The binary pose link on a serial device.
    Serial {
        /// Device path (a udev symlink survives re-enumeration).
        path: PathBuf,
        /// Baud rate.
        baud: u32,
    },
    /// JSON lines appended to a file.
    JsonFile(PathBuf),
    /// JSON lines on standard output.
    Stdout,
}

/// A running sink.
pub struct PoseSink {
    tx: crossbeam_channel::Sender<Queued>,
    // Kept to drop the oldest record when the queue is full.
    rx: crossbeam_channel::Receiver<Queued>,
    stats: Arc<SinkStats>,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

/// Backoff between reconnection attempts.
const BACKOFF_MIN: Duration = Duration::from_millis(50);
const BACKOFF_MAX: Duration = Duration::from_secs(2);
/// Bytes per write call, so one write never blocks for long.
const WRITE_CHUNK: usize = 64;
/// Bytes reserved for one JSON line (a pose with every DoF is about 1 KB).
const JSON_LINE_CAPACITY: usize = 4096;

impl PoseSink {
    /// Starts the output thread for `target` with a queue of `queue_len` records. `hello` is
    /// sent on every (re)connect; Status goes out every `status_period`.
    pub fn start(
        target: SinkTarget,
        hello: Hello,
        queue_len: usize,
        status_period: Duration,
    ) -> Result<Self, crate::Error> {
        Self::start_with_priority(target, hello, queue_len, status_period, 0)
    }

    /// [`start`](Self::start), with the output thread asking for SCHED_FIFO at
    /// `realtime_priority` (0: normal scheduling; a refusal is logged and the thread goes on at
    /// normal priority).
    pub fn start_with_priority(
        target: SinkTarget,
        hello: Hello,
        queue_len: usize,
        status_period: Duration,
        realtime_priority: u8,
    ) -> Result<Self, crate::Error> {
        let (tx, rx) = crossbeam_channel::bounded(queue_len.max(1));
        let stats = Arc::new(SinkStats::default());
        let stop = Arc::new(AtomicBool::new(false));
        let writer: Box<dyn Writer> = match &target {
            SinkTarget::Serial { path, baud } => Box::new(SerialWriter {
                path: path.clone(),
                baud: *baud,
                port: None,
            }),
            SinkTarget::JsonFile(path) => Box::new(JsonWriter::file(path)?),
            SinkTarget::Stdout => Box::new(JsonWriter {
                out: Box::new(std::io::BufWriter::new(std::io::stdout())),
                line: Vec::with_capacity(JSON_LINE_CAPACITY),
            }),
        };
        let worker = Worker {
            rx: rx.clone(),
            stats: Arc::clone(&stats),
            stop: Arc::clone(&stop),
            hello,
            status_period,
            writer,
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

/// One output medium.
trait Writer: Send {
    /// Makes sure the medium is usable; true when it is. Logs state changes itself.
    fn connect(&mut self, now: Instant) -> bool;
    /// Writes one message; an error means the medium is gone (it will be reconnected).
    fn write(&mut self, msg: &Message) -> std::io::Result<()>;
    /// Flushes buffered output.
    fn flush(&mut self) {}
}

struct SerialWriter {
    path: PathBuf,
    baud: u32,
    port: Option<PortState>,
}

enum PortState {
    Open(Box<dyn serialport::SerialPort>),
    Down {
        retry_at: Instant,
        backoff: Duration,
    },
}

impl Writer for SerialWriter {
    fn connect(&mut self, now: Instant) -> bool {
        match &self.port {
            Some(PortState::Open(_)) => return true,
            Some(PortState::Down { retry_at, .. }) if now < *retry_at => return false,
            _ => {}
        }
        let backoff = match &self.port {
            Some(PortState::Down { backoff, .. }) => *backoff,
            _ => BACKOFF_MIN,
        };
        match serialport::new(self.path.to_string_lossy(), self.baud)
            .timeout(Duration::from_millis(100))
            .open()
        {
            Ok(p) => {
                tracing::info!(
                    "pose link: {} open at {} baud",
                    self.path.display(),
                    self.baud
                );
                self.port = Some(PortState::Open(p));
                true
            }
            Err(e) => {
                if self.port.is_none() {
                    tracing::warn!(
                        "pose link: cannot open {} ({e}); retrying with backoff",
                        self.path.display()
                    );
                }
                self.port = Some(PortState::Down {
                    retry_at: now + backoff,
                    backoff: (backoff * 2).min(BACKOFF_MAX),
                });
                false
            }
        }
    }

    fn write(&mut self, msg: &Message) -> std::io::Result<()> {
        let Some(PortState::Open(port)) = self.port.as_mut() else {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotConnected,
                "port not open",
            ));
        };
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(msg, &mut frame)
            .map_err(|_| std::io::Error::other("frame does not fit"))?;
        let result = frame[..n]
            .chunks(WRITE_CHUNK)
            .try_for_each(|chunk| port.write_all(chunk));
        if let Err(e) = &result {
            tracing::warn!(
                "pose link: {} lost ({e}); reconnecting",
                self.path.display()
            );
            self.port = Some(PortState::Down {
                retry_at: Instant::now() + BACKOFF_MIN,
                backoff: BACKOFF_MIN * 2,
            });
        }
        result
    }
}

struct JsonWriter {
    out: Box<dyn Write + Send>,
    /// One line, reused: rendering a record allocates nothing once it has grown.
    line: Vec<u8>,
}

impl JsonWriter {
    fn file(path: &Path) -> Result<Self, crate::Error> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| crate::Error::io(path, e))?;
        Ok(JsonWriter {
            out: Box::new(std::io::BufWriter::new(f)),
            line: Vec::with_capacity(JSON_LINE_CAPACITY),
        })
    }
}

impl Writer for JsonWriter {
    fn connect(&mut self, _now: Instant) -> bool {
        true
    }

    fn write(&mut self, msg: &Message) -> std::io::Result<()> {
        self.line.clear();
        write_json(msg, &mut self.line).map_err(std::io::Error::other)?;
        self.line.push(b'\n');
        self.out.write_all(&self.line)
    }

    fn flush(&mut self) {
        let _ = self.out.flush();
    }
}

struct Worker {
    rx: crossbeam_channel::Receiver<Queued>,
    stats: Arc<SinkStats>,
    stop: Arc<AtomicBool>,
    hello: Hello,
    status_period: Duration,
    writer: Box<dyn Writer>,
}

impl Worker {
    fn run(mut self) {
        let started = Instant::now();
        let mut connected = false;
        let mut next_status = started + self.status_period;
        loop {
            let now = Instant::now();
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
                next_status = now + self.status_period;
                let status = self.status(started);
                connected = self.writer.write(&Message::Status(status)).is_ok();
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
                        let now = crate::clock::monotonic_us();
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

    fn status(&self, started: Instant) -> Status {
        let mut camera_drops = heapless::Vec::new();
        for c in &self.stats.camera_drops {
            let _ = camera_drops.push(c.load(Ordering::Relaxed));
        }
        Status {
            uptime_ms: started.elapsed().as_millis() as u64,
            queue_drops: self.stats.queue_drops.load(Ordering::Relaxed),
            link_drops: self.stats.link_drops.load(Ordering::Relaxed),
            camera_drops,
        }
    }
}
