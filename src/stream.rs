//! `rigtrack stream`: sends a motion's poses over an output at the camera rate, in real time,
//! flagged PREDICTED (they are not measurements), so a lab can bring up and test a downstream
//! controller before the cameras and tracker run.

use crate::body::humanoid;
use crate::clock::monotonic_us;
use crate::motion::Motion;
use crate::output::{hello_for, pose_record, Outputs, PoseInfo};
use crate::Error;
use firmware_host::PoseStatus;
use rig_config::{OutputSink, Rig};
use std::time::{Duration, Instant};

/// What a stream run did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StreamSummary {
    /// Poses handed to the sink.
    pub poses: u64,
    /// Poses written by the sink.
    pub sent: u64,
    /// Poses dropped (queue full or link down).
    pub dropped: u64,
}

/// Streams `frames` poses of `motion` (all when `None`; looping when more) at the rig's rate
/// to every one of `outputs`.
pub fn stream_motion(
    rig: &Rig,
    motion: &Motion,
    outputs: &[OutputSink],
    frames: Option<u64>,
) -> Result<StreamSummary, Error> {
    let body = humanoid(&rig.subject)?;
    let rate = rig.max_fps();
    let motion = motion.resampled(&body.skeleton, rate);
    if motion.frames().is_empty() {
        return Err(Error::Unsupported(
            "the motion has no frames to stream".into(),
        ));
    }
    let sinks = Outputs::start(
        outputs,
        &body.skeleton,
        &hello_for(&body.skeleton, rate),
        // A motion streamed has no cameras: Status reports none.
        0,
        Duration::from_secs(1),
        0,
        &crate::clock::system_clock(),
    )?;
    if sinks.is_empty() {
        return Ok(StreamSummary {
            poses: 0,
            sent: 0,
            dropped: 0,
        });
    }
    let count = frames.unwrap_or(motion.frames().len() as u64);
    let period = Duration::from_secs_f64(1.0 / rate);
    let start = Instant::now();
    for k in 0..count {
        let due = start + period.mul_f64(k as f64);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let pose = &motion.frames()[(k as usize) % motion.frames().len()];
        let now = monotonic_us();
        let info = PoseInfo {
            seq: k as u32,
            capture_us: now,
            emit_us: now,
            status: PoseStatus::Predicted,
            views_used: 0,
            icp_iterations: 0,
            residual: 0.0,
        };
        sinks.send(&pose_record(pose, &info), None);
    }
    // Counted once every queue is written out.
    let (sent, dropped) = sinks.close();
    Ok(StreamSummary {
        poses: count,
        sent,
        dropped,
    })
}
