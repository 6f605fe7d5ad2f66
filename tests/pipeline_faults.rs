//! Fault tests of the real-time loop on the simulated rig, end to end through `rigtrack run`'s
//! engine with the poses written to a real JSON-lines file: every camera drops ten frames
//! (PREDICTED records, then TRACKED again), one camera stops for good (tracking goes on with
//! the rest, DEGRADED), damaged frames (short, error-flagged, garbage) are skipped and
//! counted, frames handed over late are predicted for in real time and then passed over (one
//! pose per frame set, stamps that only rise); nothing panics and no pose is non-finite.

use rigtrack::pipeline::{run, Pace, RunOptions, RunSummary};
use serde_json::Value;

/// Frame numbers in the rig file count the 30 empty frames first: frame 130 is record 100.
const FAULTS: &str = r#"drop = ["all:130-139"]
corrupt = ["cam1:200-204:truncate", "cam2:210-212:error", "cam0:220-222:garbage"]
stop = ["cam3:300"]
late = ["all:160-160:45"]"#;

fn faulty_rig(dir: &std::path::Path) -> rig_config::Rig {
    let text = rig_config::DEFAULT_RIG_TOML
        .lines()
        .filter(|l| {
            !(l.starts_with("drop =")
                || l.starts_with("corrupt =")
                || l.starts_with("stop =")
                || l.starts_with("late ="))
        })
        .collect::<Vec<_>>()
        .join("\n")
        .replace("[sim]\n", &format!("[sim]\n{FAULTS}\n"))
        // The statuses' timing was set on the tracker's own shapes ([robust] takes the mesh).
        .replace("model = \"mesh\"", "model = \"primitives\"");
    let path = dir.join("faulty.toml");
    std::fs::write(&path, text).expect("rig written");
    rig_config::load_rig(&path).expect("the faulty rig is valid")
}

fn run_faulty(pace: Pace, frames: u64) -> (RunSummary, Vec<Value>) {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = faulty_rig(dir.path());
    let choice = rigtrack::motion::select::MotionChoice {
        duration: 20.0,
        ..Default::default()
    };
    let (walk, _) = rigtrack::motion::select::rig_motion(&rig, &choice).expect("the walk");
    let world =
        std::sync::Arc::new(rigtrack::capture::sim::SimWorld::new(&rig, &walk).expect("sim"));
    let sources = rigtrack::capture::open_rig_sources(&rig, Some(&world)).expect("sources");
    let poses = dir.path().join("poses.jsonl");
    let mut options = RunOptions::new(&rig);
    options.outputs = vec![rig_config::OutputSink::JsonLines(poses.clone())];
    options.frames = Some(frames);
    options.pace = pace;
    let summary = run(&rig, sources, options).expect("the run");
    let records = std::fs::read_to_string(&poses)
        .expect("pose file")
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).expect("whole JSON lines"))
        .filter(|v| v["type"] == "pose")
        .collect();
    (summary, records)
}

fn statuses(records: &[Value]) -> Vec<String> {
    records
        .iter()
        .map(|r| r["status"].as_str().unwrap_or("?").to_string())
        .collect()
}

fn assert_finite(records: &[Value]) {
    for r in records {
        for v in r["dofs"].as_array().expect("dofs") {
            assert!(v.as_f64().is_some_and(f64::is_finite), "{r}");
        }
    }
}

/// One test, so the two runs do not compete for this 2-core machine's CPU (the real-time run
/// would fall behind).
#[test]
fn faults_are_predicted_degraded_counted_and_never_stop_the_stream() {
    at_full_speed_faults_are_predicted_degraded_and_counted_frame_by_frame();
    in_real_time_faults_keep_the_pose_stream_going();
}

fn at_full_speed_faults_are_predicted_degraded_and_counted_frame_by_frame() {
    let (summary, records) = run_faulty(Pace::Max, 400);
    let text = summary.to_text();
    assert_eq!(records.len(), 400, "{text}");
    assert_finite(&records);
    let status = statuses(&records);
    // Every camera dropped frames 130-139: records 100-109 are the prior's, then tracking.
    for (i, s) in status.iter().enumerate().take(110).skip(100) {
        assert_eq!(s, "Predicted", "record {i}: {text}");
    }
    assert_eq!(
        status.iter().filter(|s| *s == "Predicted").count(),
        10,
        "{text}"
    );
    assert!(
        status[110..115].iter().any(|s| s == "Tracked"),
        "tracking resumes within 5 frame sets: {:?}",
        &status[108..120]
    );
    for c in &summary.cameras {
        assert_eq!(c.counters.drops, 10, "{}: {text}", c.id);
    }
    // Short and error-flagged frames are skipped and counted; those sets are DEGRADED on the
    // other three views.
    assert_eq!(summary.cameras[1].counters.corrupt, 5, "{text}");
    assert_eq!(summary.cameras[2].counters.corrupt, 3, "{text}");
    for i in (170..175).chain(180..183) {
        assert_eq!(status[i], "Degraded", "record {i}: {text}");
        assert_eq!(records[i]["views_used"], 3, "record {i}");
    }
    // cam3 stops at frame 300 (record 270): the run goes on with three views, DEGRADED.
    assert!(summary.cameras[3].counters.stalls >= 1, "{text}");
    for (i, r) in records.iter().enumerate().skip(272) {
        assert_eq!(r["status"], "Degraded", "record {i}: {text}");
        assert_eq!(r["views_used"], 3, "record {i}");
    }
    // None: the initialisation (spread over frame sets, as in real time) has a provisional
    // pose from its first set on.
    assert_eq!(summary.counts.lost, 0, "{text}");
    assert_eq!(summary.skips, 0, "full speed skips nothing: {text}");
}

fn in_real_time_faults_keep_the_pose_stream_going() {
    let (summary, records) = run_faulty(Pace::Timestamps(1.0), 330);
    let text = summary.to_text();
    assert_finite(&records);
    let status = statuses(&records);
    // The ten dropped frame sets never arrive: the drop timer predicts at the camera rate.
    let predicted: Vec<usize> = (0..status.len())
        .filter(|&i| status[i] == "Predicted")
        .collect();
    // Ten dropped, and one to three stand-ins while frame 160 is 45 ms late.
    assert!(
        (8..=15).contains(&predicted.len()),
        "{} predicted: {text}",
        predicted.len()
    );
    // The late frames came after their stand-ins had gone out: passed over, not tracked as a
    // second pose for the same frame set.
    assert!(summary.superseded >= 1, "{text}");
    let stamps: Vec<u64> = records
        .iter()
        .map(|r| r["capture_us"].as_u64().expect("capture_us"))
        .collect();
    for (i, w) in stamps.windows(2).enumerate() {
        assert!(
            w[1] > w[0],
            "record {}: capture_us {} after {} ({:?})",
            i + 1,
            w[1],
            w[0],
            &status[i.saturating_sub(2)..(i + 3).min(status.len())]
        );
    }
    let last = *predicted.last().expect("some predicted");
    // Fitted again: TRACKED, or DEGRADED where the real-time budget cut ICP short.
    assert!(
        status[last + 1..(last + 6).min(status.len())]
            .iter()
            .any(|s| s == "Tracked" || s == "Degraded"),
        "tracking resumes within 5 frame sets after the drop: {text}"
    );
    assert!(summary.cameras[3].counters.stalls >= 1, "{text}");
    assert_eq!(
        status.last().map(String::as_str),
        Some("Degraded"),
        "cam3 is gone: {text}"
    );
    // In real time, only in a set whose frames all came too late to be used (the
    // initialisation, spread over frame sets, has a provisional pose from its first set on):
    // on this 2-core machine under load the initialisation's sets, at real-time priority, can
    // hold the simulated cameras back (seen once in a few runs, in the initialisation), and
    // with no view and no track yet there is nothing to report or predict from.
    let lost: Vec<(usize, u64)> = records
        .iter()
        .enumerate()
        .filter(|(_, r)| r["status"] == "Lost")
        .map(|(i, r)| (i, r["views_used"].as_u64().unwrap_or(u64::MAX)))
        .collect();
    let seen = lost.iter().filter(|(_, views)| *views > 0).count() as u64;
    assert_eq!(seen, 0, "LOST sets (record, views) {lost:?}: {text}");
    let unseen = lost.len() as u64 - seen;
    assert!(unseen <= 2, "LOST sets (record, views) {lost:?}: {text}");
    assert_eq!(summary.counts.lost, seen + unseen, "{text}");
}
