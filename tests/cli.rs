//! The commands a lab engineer runs, end to end through the real binary on a small simulated
//! rig: record a few frames, replay the recording through `segment` with ground truth, preview,
//! and the errors a person sees for a bad argument.

mod common;

use std::path::Path;
use std::process::Command;

fn rigtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rigtrack"))
}

/// A 2-camera 320x240 version of the default rig with 3 empty frames, written to `dir`.
fn small_rig(dir: &Path) -> std::path::PathBuf {
    let text = common::small_rig_text("empty_frames = 3\n", "YUYV")
        .replace("[segmentation]\n", "[segmentation]\nlearn_frames = 3\n");
    assert!(
        text.contains("learn_frames = 3"),
        "the default rig has a [segmentation] table"
    );
    let path = dir.join("small.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Records 8 frame sets of the small rig (with `extra` arguments) into `dir/rec`; the
/// recording and the command's output (it must succeed).
fn record_small(dir: &Path, extra: &[&str]) -> (std::path::PathBuf, std::process::Output) {
    let rig = small_rig(dir);
    let rec = dir.join("rec");
    let out = rigtrack()
        .arg("record")
        .args(extra)
        .arg("--rig")
        .arg(&rig)
        .arg("--out")
        .arg(&rec)
        .args(["--frames", "8", "--duration", "1"])
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    (rec, out)
}

#[test]
fn record_then_segment_the_recording_with_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, out) = record_small(dir.path(), &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("recorded 8 frame sets from 2 cameras"),
        "{stdout}"
    );
    let check = rigtrack()
        .arg("check-rig")
        .arg(rec.join("rig.toml"))
        .output()
        .unwrap();
    assert_eq!(
        check.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );

    let masks = dir.path().join("masks");
    let out = rigtrack()
        .args(["segment", "--rig"])
        .arg(rec.join("rig.toml"))
        .arg("--out")
        .arg(&masks)
        .args(["--frames", "5", "--refine", "true", "--overlay"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    common::assert_succeeded(&out);
    assert!(stdout.contains("cam0: 5 frames, fast mask F1"), "{stdout}");
    assert!(stdout.contains("refined F1"), "{stdout}");
    // Frames 3..7 have the subject (3 empty frames learned the background).
    let mut painted = 0;
    for seq in 3..8 {
        assert!(
            masks.join("cam1").join(format!("{seq:06}.png")).exists(),
            "mask {seq}"
        );
        // The overlay: the frame in colour, the mask's errors against the recording's exact
        // masks painted (a handful of pixels on the outline at least).
        let overlay = image::open(masks.join("cam1").join(format!("{seq:06}-overlay.png")))
            .unwrap()
            .to_rgb8();
        assert_eq!(overlay.dimensions(), (320, 240));
        painted += overlay
            .pixels()
            .filter(|p| {
                **p == rigtrack::segment::overlay::MISSED
                    || **p == rigtrack::segment::overlay::FALSE_POSITIVE
            })
            .count();
    }
    assert!(painted > 0, "no errors painted in five overlays");
}

#[test]
fn preview_writes_one_picture_per_camera_and_bad_arguments_are_explained() {
    let dir = tempfile::tempdir().unwrap();
    let rig = small_rig(dir.path());
    let out = rigtrack()
        .args(["preview", "--rig"])
        .arg(&rig)
        .arg("--out")
        .arg(dir.path().join("p"))
        .args(["--frame", "5", "--scale", "0.5", "--duration", "1"])
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let img = image::open(dir.path().join("p/cam1.png")).unwrap();
    assert_eq!((img.width(), img.height()), (160, 120));

    let out = rigtrack()
        .args(["preview", "--rig"])
        .arg(&rig)
        .arg("--out")
        .arg(dir.path().join("q"))
        .args(["--frame", "100000", "--duration", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("end of stream"));

    let out = rigtrack()
        .args(["record", "--rig"])
        .arg(&rig)
        .arg("--out")
        .arg(dir.path().join("r"))
        .args(["--motion", "no/such.bvh"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no/such.bvh:0: cannot read the BVH file"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let out = rigtrack()
        .args([
            "stream",
            "--output",
            "serial:/dev/ttyUSB9@115200",
            "--frames",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("115200 baud cannot carry 60 poses/s"));
}

#[test]
fn eval_prints_its_json_keys_and_writes_a_report() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let out = rigtrack()
        .args([
            "eval",
            "--frames",
            "12",
            "--duration",
            "2",
            "--json",
            "--report",
        ])
        .arg(&report)
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "frames",
        "frames_tracked",
        "frames_degraded",
        "frames_predicted",
        "frames_lost",
        "knee_mae_deg",
        "knee_mae_deg_drops",
        "elbow_mae_deg",
        "joint_mae_deg",
        "mpjpe_mm",
        "root_err_mm",
        "offset_mm",
        "fps",
        "track_ms_p50",
        "track_ms_p99",
    ] {
        assert!(v.get(key).is_some(), "missing key {key} in {v}");
    }
    assert_eq!(v["offset_mm"].as_array().map(Vec::len), Some(3), "{v}");
    assert_eq!(v["frames"], 12);
    assert!(v["knee_mae_deg_drops"].is_null());
    // A provisional pose from the first frame set on, while the initialisation (spread over
    // frame sets) searches and refines; none lost.
    assert_eq!(v["frames_lost"], 0, "{v}");
    assert_eq!(v["init_sets"], 0, "{v}");
    for f in ["metrics.json", "frames.csv", "knees.png"] {
        assert!(report.join(f).exists(), "{f} not written");
    }
    let csv = std::fs::read_to_string(report.join("frames.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        13,
        "a header and one line per frame set"
    );
    let overlays = std::fs::read_dir(&report)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.file_name().to_string_lossy().starts_with("overlay_"))
        })
        .count();
    assert!(overlays >= 1);
}

#[test]
fn eval_explains_bad_arguments() {
    let out = rigtrack()
        .args(["eval", "--drop", "all:70-60"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--drop"), "{err}");
    let out = rigtrack()
        .args(["eval", "--duration", "1", "--start", "5000"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--start 5000 leaves none"), "{err}");
}

/// Runs `cmd` with `--summary PATH`, checks it succeeded, and returns its standard error and
/// the summary it wrote.
fn run_with_summary(
    cmd: &mut std::process::Command,
    path: &std::path::Path,
) -> (String, serde_json::Value) {
    let out = cmd.arg("--summary").arg(path).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let summary = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    (stderr, summary)
}

#[test]
fn run_streams_every_pose_and_records_the_tracked_motion_as_bvh() {
    let dir = tempfile::tempdir().unwrap();
    let (poses, bvh, summary) = (
        dir.path().join("poses.jsonl"),
        dir.path().join("tracked.bvh"),
        dir.path().join("summary.json"),
    );
    let (stderr, summary) = run_with_summary(
        rigtrack()
            .args(["run", "--frames", "60", "--replay-speed", "max", "--output"])
            .arg(format!("jsonl:{}", poses.display()))
            .arg("--record-bvh")
            .arg(&bvh),
        &summary,
    );
    for key in [
        "frame_sets",
        "fps",
        "latency_ms_p50",
        "latency_ms_p99",
        "status",
        "drops",
        "cameras",
        "skips",
        "realtime_priority",
    ] {
        assert!(summary.get(key).is_some(), "summary key {key}: {summary}");
    }
    assert_eq!(summary["frame_sets"], 60, "{summary}");
    // As fast as it goes there is no deadline, so no real-time priority.
    assert_eq!(summary["realtime_priority"], 0, "{summary}");
    assert!(stderr.contains("no deadline to keep"), "{stderr}");
    let records: Vec<serde_json::Value> = std::fs::read_to_string(&poses)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .filter(|v: &serde_json::Value| v["type"] == "pose")
        .collect();
    assert_eq!(records.len(), 60);
    // The BVH holds the same tracked poses: it reads back onto the tracker's skeleton and
    // its root follows the streamed root positions.
    let rig = rig_config::default_rig().unwrap();
    let body = rigtrack::body::humanoid(&rig.subject).unwrap();
    let motion = rigtrack::motion::load_bvh_motion(&bvh, &body.skeleton, &rig.subject.bvh).unwrap();
    assert_eq!(motion.frames().len(), 60);
    for k in [0, 30, 59] {
        let t = motion.frames()[k].root_translation();
        let p = &records[k]["root_position"];
        let streamed = [0, 1, 2].map(|i| p[i].as_f64().unwrap());
        let d = ((t.x - streamed[0]).powi(2)
            + (t.y - streamed[1]).powi(2)
            + (t.z - streamed[2]).powi(2))
        .sqrt();
        assert!(
            d < 0.01,
            "frame {k}: BVH root {t:?} vs streamed {streamed:?}"
        );
    }
}

/// The frame log's rows of `path`: (seq, status, the cameras' CRC fields).
fn frame_log_rows(path: &Path) -> Vec<(String, String, Vec<String>)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("seq,capture_us,status,cam0_crc32,cam1_crc32")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].to_string(),
                f[2].to_string(),
                f[3..].iter().map(|s| s.to_string()).collect(),
            )
        })
        .collect()
}

/// Replays the recording `rec` at full speed, prior off, with a frame log to `log` and `extra`
/// arguments; the run must succeed.
fn replay_with_frame_log(rec: &Path, log: &Path, extra: &[&std::ffi::OsStr]) {
    let out = rigtrack()
        .args(["run", "--replay-speed", "max", "--prior", "off"])
        .args(["--output", "none", "--rig"])
        .arg(rec.join("rig.toml"))
        .arg("--frame-log")
        .arg(log)
        .args(extra)
        .output()
        .unwrap();
    common::assert_succeeded(&out);
}

#[test]
fn a_live_run_asks_for_real_time_priority_and_says_what_it_got() {
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let (stderr, summary) = run_with_summary(
        rigtrack().args(["run", "--frames", "20", "--output", "none"]),
        &summary,
    );
    // The default rig asks for SCHED_FIFO 20: granted (root, CAP_SYS_NICE) or refused with
    // the reason, and the summary agrees with what the run said.
    match summary["realtime_priority"].as_u64() {
        Some(20) => assert!(
            stderr.contains("real-time priority 20 (SCHED_FIFO)"),
            "{stderr}"
        ),
        Some(0) => assert!(stderr.contains("refused real-time priority 20"), "{stderr}"),
        other => panic!("realtime_priority {other:?}: {summary}"),
    }
}
#[test]
fn raw_frames_the_frame_log_and_saved_backgrounds_agree() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, _) = record_small(dir.path(), &["--raw"]);
    let frame_bytes = 320 * 240 * 2;
    let raw: Vec<Vec<u8>> = ["cam0", "cam1"]
        .iter()
        .map(|c| std::fs::read(rec.join(c).join("frames.raw")).unwrap())
        .collect();
    assert!(raw.iter().all(|r| r.len() == 8 * frame_bytes));
    let crc = |cam: usize, k: usize| {
        format!(
            "{:08x}",
            crc32fast::hash(&raw[cam][k * frame_bytes..(k + 1) * frame_bytes])
        )
    };

    // Learning in the run: 3 Learning rows (no seq), then a pose record per frame set, each
    // naming the raw frames it came from.
    let log = dir.path().join("learned.csv");
    replay_with_frame_log(&rec, &log, &[]);
    let rows = frame_log_rows(&log);
    assert_eq!(rows.len(), 8);
    for (k, (seq, status, crcs)) in rows.iter().enumerate() {
        if k < 3 {
            assert_eq!((seq.as_str(), status.as_str()), ("", "Learning"));
        } else {
            assert_eq!(seq, &(k - 3).to_string());
        }
        assert_eq!(crcs, &vec![crc(0, k), crc(1, k)], "row {k}");
    }

    // A background saved by `segment` and loaded by `run`: nothing to learn, every frame set
    // gets a pose record.
    let bg = dir.path().join("bg");
    let out = rigtrack()
        .args(["segment", "--frames", "1", "--rig"])
        .arg(rec.join("rig.toml"))
        .arg("--out")
        .arg(dir.path().join("masks"))
        .arg("--save-background")
        .arg(&bg)
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let log = dir.path().join("loaded.csv");
    replay_with_frame_log(&rec, &log, &["--load-background".as_ref(), bg.as_os_str()]);
    let rows = frame_log_rows(&log);
    assert_eq!(rows.len(), 8);
    assert!(rows.iter().all(|(_, status, _)| status != "Learning"));
    assert_eq!(rows[0].0, "0");

    // A background directory without the camera's file is named in the error.
    let out = rigtrack()
        .args(["run", "--replay-speed", "max", "--output", "none"])
        .arg("--rig")
        .arg(rec.join("rig.toml"))
        .arg("--load-background")
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("cam0.rtbg"), "{stderr}");
}

/// `eval --json` of the built-in walk with the rendered subject (the primitives) `perturb` off
/// the model.
fn eval_with_perturbation(perturb: &str) -> serde_json::Value {
    let out = rigtrack()
        .args(["eval", "--frames", "60", "--subject", "primitives"])
        .args(["--perturb", perturb, "--json"])
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_track_that_fits_its_images_badly_is_reported_degraded() {
    // The default subject (5 % / 15 % off the model) tracks well and is reported TRACKED.
    let right = eval_with_perturbation("0.05");
    // Fitted from the first frame set on; the initialisation's provisional poses until it ends
    // are DEGRADED, none after.
    let provisional = u64::from(rigtrack::track::init::INIT_FRAME_SETS - 1);
    assert_eq!(right["frames_tracked"], 60, "{right}");
    assert_eq!(right["frames_degraded"], provisional, "{right}");
    // Limbs 17 % and their radii 51 % off the model: ICP still fits, badly (MPJPE ~170 mm
    // before actor calibration, ~50 mm with it over these 60 sets, while it is still
    // calibrating), and the poses must say so rather than go out as TRACKED.
    let wrong = eval_with_perturbation("0.17");
    let mpjpe = |v: &serde_json::Value| v["mpjpe_mm"].as_f64().unwrap();
    assert!(mpjpe(&wrong) > 1.5 * mpjpe(&right), "{wrong}\n{right}");
    assert!(wrong["frames_degraded"].as_u64().unwrap() >= 45, "{wrong}");
}

#[test]
fn the_eval_suite_runs_every_rig_clip_and_seed_and_writes_a_row_each() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("suite.csv");
    let motions = common::clip("run.bvh");
    let out = rigtrack()
        .args([
            "eval-suite",
            "--clip",
            "run.bvh:20",
            "--seeds",
            "1-2",
            "--clips-dir",
        ])
        .arg(motions.parent().unwrap())
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("| sim-4cam | run | 2 |") && table.contains("| sim-8cam | run | 2 |"),
        "{table}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 4, "a header and 2 rigs x 2 seeds: {text}");
    assert!(lines[0].starts_with("rig,clip,seed,frames,pck50,worst_miss_run,init_sets"));
    for row in &lines[1..] {
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(f[3], "20", "20 frame sets evaluated: {row}");
        let pck: f64 = f[4].parse().unwrap();
        assert!((0.0..=1.0).contains(&pck), "{row}");
    }
    // A bad seed range is refused with what to write.
    let out = rigtrack()
        .args(["eval-suite", "--seeds", "ten"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("FIRST-LAST"));
}

#[test]
fn project_prints_where_known_points_land_in_each_camera() {
    // The default rig's cameras all look at the volume's centre, (0, 1, 0) (to 10⁻⁵ px: the
    // rig file's extrinsics have six decimals); a point 10 m
    // behind the volume is in front of cam0 and cam1 only.
    let out = rigtrack()
        .args(["project", "--json", "0", "1", "0", "0", "0", "-10"])
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let cams = v.as_object().unwrap();
    assert_eq!(cams.len(), 4, "{v}");
    for (id, points) in cams {
        let centre = &points[0];
        assert!(
            (centre[0].as_f64().unwrap() - 320.0).abs() < 1e-3
                && (centre[1].as_f64().unwrap() - 240.0).abs() < 1e-3,
            "{id}: {centre}"
        );
    }
    assert!(v["cam0"][1].is_array() && v["cam2"][1].is_null(), "{v}");
    // In words: behind, outside, a pixel.
    let out = rigtrack()
        .args(["project", "0", "0", "-10", "3", "0", "3"])
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("behind the camera"), "{text}");
    assert!(text.contains("outside the image"), "{text}");
    assert!(text.contains("pixel ("), "{text}");
    // Coordinates that are not whole points are refused.
    let out = rigtrack()
        .args(["project", "0", "1", "0", "2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("three finite numbers each"));
}
