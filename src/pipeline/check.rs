//! `rigtrack capture-check`: the capture threads and the synchronizer without the tracker, to
//! see whether a rig's cameras deliver what tracking needs: rising sequence numbers (a gap is
//! a dropped frame), timestamps on the monotonic clock, frame sets grouped within the
//! tolerance, and how long frames take from their timestamp to the application.

use super::capture::{Cameras, CaptureEvent, Pace};
use super::sync::{CameraCounters, Synchronizer};
use crate::capture::FrameSource;
use crate::clock::monotonic_us;
use crate::latency::LatencyHistogram;
use crate::Error;
use crossbeam_channel::RecvTimeoutError;
use rig_config::Rig;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// One camera's part of a capture check.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCheck {
    /// Camera id.
    pub id: String,
    /// What the synchronizer counted (drops are sequence gaps).
    pub counters: CameraCounters,
    /// Frames stamped on CLOCK_MONOTONIC.
    pub monotonic_frames: u64,
    /// The camera failed and was marked gone, with the reason.
    pub gone: Option<String>,
    /// From a frame's capture timestamp to its arrival in the pool, median, ms (monotonic
    /// frames only).
    pub delivery_ms_p50: f64,
    /// The same, 99th percentile, ms.
    pub delivery_ms_p99: f64,
}

/// What a capture check saw.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureReport {
    /// Frame sets handed out by the synchronizer.
    pub frame_sets: u64,
    /// Of those, sets with every camera's frame.
    pub complete_sets: u64,
    /// Spread of a set's capture timestamps (latest − earliest), median, ms.
    pub spread_ms_p50: f64,
    /// The same, 99th percentile, ms.
    pub spread_ms_p99: f64,
    /// The same, largest, ms.
    pub spread_ms_max: f64,
    /// The rig's grouping tolerance, ms.
    pub tolerance_ms: f64,
    /// Wall time, s.
    pub duration_s: f64,
    /// Per camera.
    pub cameras: Vec<CameraCheck>,
}

impl CaptureReport {
    /// The report as one JSON object.
    pub fn to_json(&self) -> String {
        let cameras: serde_json::Map<String, serde_json::Value> = self
            .cameras
            .iter()
            .map(|c| {
                let mut fields = c.counters.json_fields();
                fields.insert("monotonic_frames".into(), c.monotonic_frames.into());
                fields.insert("gone".into(), c.gone.clone().into());
                fields.insert("delivery_ms_p50".into(), c.delivery_ms_p50.into());
                fields.insert("delivery_ms_p99".into(), c.delivery_ms_p99.into());
                (c.id.clone(), serde_json::Value::Object(fields))
            })
            .collect();
        serde_json::json!({
            "frame_sets": self.frame_sets,
            "complete_sets": self.complete_sets,
            "spread_ms_p50": self.spread_ms_p50,
            "spread_ms_p99": self.spread_ms_p99,
            "spread_ms_max": self.spread_ms_max,
            "tolerance_ms": self.tolerance_ms,
            "duration_s": self.duration_s,
            "cameras": cameras,
        })
        .to_string()
    }

    /// A few lines for people.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "{} frame sets in {:.1} s, {} complete; timestamp spread within a set p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms (tolerance {:.2} ms)\n",
            self.frame_sets,
            self.duration_s,
            self.complete_sets,
            self.spread_ms_p50,
            self.spread_ms_p99,
            self.spread_ms_max,
            self.tolerance_ms
        );
        for c in &self.cameras {
            let k = &c.counters;
            s += &format!(
                "{}: {} frames, {} dropped (sequence gaps), {} not rising, {} damaged, {} late, {} stalls, {} on the monotonic clock, delivery p50 {:.2} ms p99 {:.2} ms{}\n",
                c.id,
                k.frames,
                k.drops,
                k.reordered,
                k.corrupt,
                k.late,
                k.stalls,
                c.monotonic_frames,
                c.delivery_ms_p50,
                c.delivery_ms_p99,
                c.gone.as_ref().map_or(String::new(), |g| format!(", GONE: {g}"))
            );
        }
        s
    }
}

/// Captures `frames` frame sets (or until the sources end or `stop` is set) from `sources`
/// through the capture threads and the synchronizer, and reports what arrived.
pub fn capture_check(
    rig: &Rig,
    sources: Vec<Box<dyn FrameSource>>,
    frames: u64,
    stop: Arc<AtomicBool>,
) -> Result<CaptureReport, Error> {
    let n = sources.len();
    let rate = rig.max_fps().max(1.0);
    let period_us = (1e6 / rate) as u64;
    let tolerance = u64::from(rig.sync.tolerance_us);
    let cameras = Cameras::start(
        rig,
        sources,
        Pace::Timestamps(1.0),
        0,
        crate::clock::system_clock(),
    )?;
    let mut sync = Synchronizer::new(
        cameras.free.clone(),
        tolerance,
        Some(tolerance + period_us / 2),
    );
    let rx = &cameras.events;
    let mut monotonic = vec![0u64; n];
    let mut gone: Vec<Option<String>> = vec![None; n];
    let delivery: Vec<LatencyHistogram> = (0..n).map(|_| LatencyHistogram::new()).collect();
    let spread = LatencyHistogram::new();
    let (mut sets, mut complete) = (0u64, 0u64);
    let started = monotonic_us();
    while sets < frames && !stop.load(Ordering::Relaxed) {
        match rx.recv_timeout(Duration::from_micros(period_us / 2)) {
            Ok(CaptureEvent::Frame { camera, slot }) => {
                if slot.meta.monotonic_clock {
                    monotonic[camera] += 1;
                    delivery[camera].record(slot.arrived_us.saturating_sub(slot.meta.timestamp_us));
                }
                sync.frame(camera, slot);
            }
            Ok(CaptureEvent::Stalled { camera }) => sync.stalled(camera),
            Ok(CaptureEvent::Ended { camera }) => sync.ended(camera),
            Ok(CaptureEvent::Failed { camera, error }) => {
                tracing::error!("camera {} is gone: {error}", cameras.ids[camera]);
                gone[camera] = Some(error.to_string());
                sync.gone(camera);
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                for c in 0..n {
                    sync.ended(c);
                }
            }
        }
        while let Some(set) = sync.next(monotonic_us(), false) {
            sets += 1;
            if set.missing(n) == 0 {
                complete += 1;
            }
            spread.record(set.spread_us);
            sync.release(set);
        }
        if sync.finished() {
            break;
        }
    }
    let duration_s = monotonic_us().saturating_sub(started) as f64 / 1e6;
    let ids = cameras.ids.clone();
    cameras.stop();
    Ok(CaptureReport {
        frame_sets: sets,
        complete_sets: complete,
        spread_ms_p50: spread.quantile_ms(0.5),
        spread_ms_p99: spread.quantile_ms(0.99),
        spread_ms_max: spread.max_us() as f64 / 1000.0,
        tolerance_ms: tolerance as f64 / 1000.0,
        duration_s,
        cameras: ids
            .iter()
            .enumerate()
            .map(|(c, id)| CameraCheck {
                id: id.clone(),
                counters: sync.counters(c),
                monotonic_frames: monotonic[c],
                gone: gone[c].clone(),
                delivery_ms_p50: delivery[c].quantile_ms(0.5),
                delivery_ms_p99: delivery[c].quantile_ms(0.99),
            })
            .collect(),
    })
}
