//! The run summary: what a run did, printed at its end and written as JSON by `--summary`.

use super::sync::CameraCounters;
use firmware_host::PoseStatus;

/// Frame sets by the status of their pose.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StatusCounts {
    /// Fitted with every view.
    pub tracked: u64,
    /// Fitted with fewer views, or a poor fit.
    pub degraded: u64,
    /// From the motion prior alone.
    pub predicted: u64,
    /// No pose.
    pub lost: u64,
    /// Frame sets used to learn the background before tracking began (no pose sent).
    pub learning: u64,
}

impl StatusCounts {
    /// Counts one pose.
    pub fn add(&mut self, status: PoseStatus) {
        match status {
            PoseStatus::Tracked => self.tracked += 1,
            PoseStatus::Degraded => self.degraded += 1,
            PoseStatus::Predicted => self.predicted += 1,
            PoseStatus::Lost => self.lost += 1,
        }
    }
}

/// One camera's part of the run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CameraSummary {
    /// Camera id.
    pub id: String,
    /// What the synchronizer counted.
    pub counters: CameraCounters,
    /// The camera failed during the run and was marked gone.
    pub gone: bool,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Frame sets tracked or predicted (background learning not counted).
    pub frame_sets: u64,
    /// Wall time of the loop, seconds.
    pub duration_s: f64,
    /// Frame sets per second over the loop.
    pub fps: f64,
    /// Latency from a frame set's last frame reaching the pool to its pose bytes written
    /// (to the hand-over when the output is `none`), median, milliseconds.
    pub latency_ms_p50: f64,
    /// The same, 99th percentile, milliseconds.
    pub latency_ms_p99: f64,
    /// The same, longest, milliseconds.
    pub latency_ms_max: f64,
    /// Segmentation and tracking time per frame set, median, milliseconds.
    pub track_ms_p50: f64,
    /// The same, 99th percentile, milliseconds.
    pub track_ms_p99: f64,
    /// The per-frame-set time budget, milliseconds (0: none).
    pub budget_ms: f64,
    /// Frame sets whose ICP the budget cut short (flagged DEGRADED).
    pub budget_cuts: u64,
    /// Frame sets per status.
    pub counts: StatusCounts,
    /// Per camera.
    pub cameras: Vec<CameraSummary>,
    /// Frame sets passed over to catch up (or pushed out while waiting).
    pub skips: u64,
    /// Frame sets whose frames all came after the drop timer had predicted a stand-in for
    /// their slot, passed over (one pose per slot).
    pub superseded: u64,
    /// Pose records written by the output.
    pub poses_sent: u64,
    /// Pose records the output dropped (full queue, link down).
    pub poses_dropped: u64,
    /// The SCHED_FIFO priority the tracking threads ran at; 0: normal scheduling.
    pub realtime_priority: u8,
    /// How the latency path was scheduled, in words (with the reason when real-time priority
    /// was refused).
    pub scheduling: String,
}

impl RunSummary {
    /// The summary as one JSON object; its keys are documented in the README and stable.
    pub fn to_json(&self) -> String {
        let mut cameras = serde_json::Map::new();
        let mut drops = serde_json::Map::new();
        for c in &self.cameras {
            let k = &c.counters;
            drops.insert(c.id.clone(), k.drops.into());
            let mut fields = k.json_fields();
            fields.insert("gone".into(), c.gone.into());
            cameras.insert(c.id.clone(), serde_json::Value::Object(fields));
        }
        let c = &self.counts;
        serde_json::json!({
            "frame_sets": self.frame_sets,
            "duration_s": self.duration_s,
            "fps": self.fps,
            "latency_ms_p50": self.latency_ms_p50,
            "latency_ms_p99": self.latency_ms_p99,
            "latency_ms_max": self.latency_ms_max,
            "track_ms_p50": self.track_ms_p50,
            "track_ms_p99": self.track_ms_p99,
            "budget_ms": self.budget_ms,
            "budget_cuts": self.budget_cuts,
            "status": {
                "tracked": c.tracked,
                "degraded": c.degraded,
                "predicted": c.predicted,
                "lost": c.lost,
            },
            "learning_frame_sets": c.learning,
            "drops": drops,
            "cameras": cameras,
            "skips": self.skips,
            "superseded": self.superseded,
            "poses_sent": self.poses_sent,
            "poses_dropped": self.poses_dropped,
            "realtime_priority": self.realtime_priority,
        })
        .to_string()
    }

    /// A few lines for people.
    pub fn to_text(&self) -> String {
        let c = &self.counts;
        let mut s = format!(
            "{} frame sets in {:.1} s ({:.1} per second): {} tracked, {} degraded, {} predicted, {} lost ({} more learned the background)\n",
            self.frame_sets, self.duration_s, self.fps, c.tracked, c.degraded, c.predicted, c.lost, c.learning
        );
        s += &format!(
            "latency (last frame in to pose bytes out): p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms\n",
            self.latency_ms_p50, self.latency_ms_p99, self.latency_ms_max
        );
        s += &format!(
            "tracking per frame set: p50 {:.2} ms, p99 {:.2} ms",
            self.track_ms_p50, self.track_ms_p99
        );
        s += &if self.budget_ms > 0.0 {
            format!(
                "; budget {:.1} ms, ICP cut short in {} frame sets (DEGRADED)\n",
                self.budget_ms, self.budget_cuts
            )
        } else {
            "; no time budget\n".to_string()
        };
        s += &format!("scheduling: {}\n", self.scheduling);
        for cam in &self.cameras {
            let k = &cam.counters;
            s += &format!(
                "{}: {} frames, {} dropped, {} corrupt, {} late, missing from {} sets{}{}\n",
                cam.id,
                k.frames,
                k.drops,
                k.corrupt,
                k.late,
                k.missing,
                if k.stalls > 0 {
                    format!(", stalled {} times", k.stalls)
                } else {
                    String::new()
                },
                if cam.gone { ", GONE" } else { "" }
            );
        }
        s += &format!(
            "{} frame sets skipped to keep up; {} poses written, {} dropped by the output\n",
            self.skips, self.poses_sent, self.poses_dropped
        );
        if self.superseded > 0 {
            s += &format!(
                "{} frame sets came after their predicted stand-in and were passed over\n",
                self.superseded
            );
        }
        s
    }
}
