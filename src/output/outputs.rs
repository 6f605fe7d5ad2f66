//! Several sinks at once: each [`PoseSink`] has its own thread and bounded queue, so a slow or
//! failed one drops and counts its own records without touching the others or the tracker.

use super::sink::{PoseSink, SinkStats};
use crate::body::Skeleton;
use crate::clock::SharedClock;
use crate::Error;
use firmware_host::{Hello, PoseRecord};
use rig_config::OutputSink;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Records queued per sink before the oldest is dropped (about a second at 60 poses/s).
pub const QUEUE_LEN: usize = 64;

/// The running sinks of a run, in the order they were given.
pub struct Outputs {
    sinks: Vec<PoseSink>,
}

impl Outputs {
    /// Opens every output (`none` entries are skipped) and starts its thread, asking for
    /// SCHED_FIFO at `realtime_priority` (0: normal scheduling), on the run's `clock`, for poses
    /// of `skeleton` (described by `hello`); Status
    /// reports `cameras` dropped-frame counts (the rig's cameras, in rig order). An output
    /// that cannot be opened is an error naming it, before anything runs.
    pub fn start(
        outputs: &[OutputSink],
        skeleton: &Skeleton,
        hello: &Hello,
        cameras: usize,
        status_period: Duration,
        realtime_priority: u8,
        clock: &SharedClock,
    ) -> Result<Self, Error> {
        let mut sinks = Vec::with_capacity(outputs.len());
        for output in outputs {
            if let Some(sink) = super::open(output, skeleton)? {
                sinks.push(PoseSink::start_with_priority(
                    sink,
                    hello.clone(),
                    QUEUE_LEN,
                    status_period,
                    realtime_priority,
                    clock,
                )?);
            }
        }
        let outputs = Outputs { sinks };
        outputs.set_cameras(cameras);
        Ok(outputs)
    }

    /// The running sinks.
    pub fn sinks(&self) -> &[PoseSink] {
        &self.sinks
    }

    /// True when no output writes anything.
    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }

    /// Queues `record` on every sink (never blocks); `arrived_us` is when its frame set's last
    /// frame arrived (monotonic µs), for the latency each sink measures.
    pub fn send(&self, record: &PoseRecord, arrived_us: Option<u64>) {
        for sink in &self.sinks {
            match arrived_us {
                Some(a) => sink.send_timed(record.clone(), a),
                None => sink.send(record.clone()),
            }
        }
    }

    /// Sets how many cameras the rig has: every sink's Status reports that many dropped-frame
    /// counts, in rig order.
    fn set_cameras(&self, cameras: usize) {
        for sink in &self.sinks {
            sink.stats().cameras.store(cameras, Ordering::Relaxed);
        }
    }

    /// Sets camera `camera`'s dropped-frame count, which every sink's Status reports.
    pub fn set_camera_drops(&self, camera: usize, drops: u32) {
        for sink in &self.sinks {
            if let Some(c) = sink.stats().camera_drops.get(camera) {
                c.store(drops, Ordering::Relaxed);
            }
        }
    }

    /// Records written by all sinks together, and dropped (queue full or medium down), so far.
    pub fn totals(&self) -> (u64, u64) {
        totals(self.sinks.iter().map(|s| s.stats().as_ref()))
    }

    /// Writes what is queued on every sink, stops their threads, and returns the final
    /// [`totals`](Self::totals).
    pub fn close(self) -> (u64, u64) {
        let stats: Vec<_> = self.sinks.iter().map(|s| s.stats().clone()).collect();
        for sink in self.sinks {
            sink.close();
        }
        totals(stats.iter().map(|s| s.as_ref()))
    }
}

/// Written and dropped records summed over `stats`.
fn totals<'a>(stats: impl Iterator<Item = &'a SinkStats>) -> (u64, u64) {
    stats.fold((0, 0), |(sent, dropped), st| {
        (
            sent + st.sent.load(Ordering::Relaxed),
            dropped
                + u64::from(st.queue_drops.load(Ordering::Relaxed))
                + u64::from(st.link_drops.load(Ordering::Relaxed)),
        )
    })
}
