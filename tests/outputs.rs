//! Several outputs at once, through the real binary: every sink gets every pose, a rig file can
//! list several `[[output]]` entries, and an output that cannot be opened stops the run at
//! start-up with a message that names it.

use std::path::Path;
use std::process::{Command, Output};

fn rigtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rigtrack"))
}

/// The pose lines of a JSON-lines file, in order.
fn pose_lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .filter(|l| l.starts_with("{\"type\":\"pose\""))
        .map(str::to_string)
        .collect()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn two_json_outputs_receive_the_same_poses() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.jsonl"), dir.path().join("b.jsonl"));
    let out = rigtrack()
        .args(["run", "--frames", "300", "--replay-speed", "max"])
        .arg("--output")
        .arg(format!("jsonl:{}", a.display()))
        .arg("--output")
        .arg(format!("jsonl:{}", b.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let (pa, pb) = (pose_lines(&a), pose_lines(&b));
    assert_eq!(pa.len(), 300, "every frame set's pose in A");
    assert_eq!(pa, pb, "A and B hold the same poses, byte for byte");
    assert!(
        stderr(&out).contains("600 poses written, 0 dropped"),
        "both sinks counted: {}",
        stderr(&out)
    );
}

#[test]
fn a_rig_file_lists_several_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let rig = rig_config::DEFAULT_RIG_TOML;
    let start = rig
        .find("[output]")
        .expect("the default rig has an [output] table");
    let end = start + rig[start..].find("\n\n").unwrap_or(rig.len() - start);
    let listed = format!(
        "{}[[output]]\nsink = \"jsonl:a.jsonl\"\n\n[[output]]\nsink = \"jsonl:b.jsonl\"{}",
        &rig[..start],
        &rig[end..]
    );
    let path = dir.path().join("two-outputs.toml");
    std::fs::write(&path, &listed).unwrap();
    let out = rigtrack()
        .args(["run", "--frames", "40", "--replay-speed", "max", "--rig"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let (pa, pb) = (
        pose_lines(&dir.path().join("a.jsonl")),
        pose_lines(&dir.path().join("b.jsonl")),
    );
    assert_eq!(pa.len(), 40);
    assert_eq!(pa, pb);

    // A bad entry is located by its index.
    let bad = listed.replace("jsonl:b.jsonl", "carrier-pigeon:x");
    std::fs::write(&path, bad).unwrap();
    let out = rigtrack().arg("check-rig").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("output[1].sink") && stderr(&out).contains("carrier-pigeon"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn an_output_that_cannot_open_stops_the_run_at_start_up() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.jsonl");
    let not_a_port = dir.path().join("plain-file");
    std::fs::write(&not_a_port, "").unwrap();
    for (bad, says) in [
        (
            format!(
                "jsonl:{}",
                dir.path().join("no-such-dir/poses.jsonl").display()
            ),
            "check that its directory exists",
        ),
        (
            format!("serial:{}@921600", not_a_port.display()),
            "cannot open it as a serial port",
        ),
        // `.invalid` never resolves (RFC 2606).
        (
            "vmc:receiver.invalid:39539".to_string(),
            "cannot resolve receiver.invalid",
        ),
    ] {
        let out = rigtrack()
            .args(["run", "--frames", "30", "--replay-speed", "max"])
            .arg("--output")
            .arg(format!("jsonl:{}", good.display()))
            .arg("--output")
            .arg(&bad)
            .output()
            .unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{bad}: {err}");
        assert!(err.contains(&bad) && err.contains(says), "{bad}: {err}");
        assert!(
            !std::fs::read_to_string(&good)
                .unwrap_or_default()
                .contains("\"type\":\"pose\""),
            "nothing was tracked or sent before the error"
        );
    }
}

#[test]
fn a_failed_output_drops_its_own_records_and_the_others_get_every_pose() {
    use rigtrack::output::{hello_for, pose_record, Outputs, PoseInfo};
    use serialport::{SerialPort, TTYPort};
    let dir = tempfile::tempdir().unwrap();
    let jsonl = dir.path().join("poses.jsonl");
    // A serial port whose other end goes away right after it is opened.
    let (master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    let pty = slave.name().expect("pty name");
    let outputs = [
        rig_config::OutputSink::Serial {
            path: pty.clone().into(),
            baud: 921_600,
        },
        rig_config::OutputSink::JsonLines(jsonl.clone()),
    ];
    let model = rigtrack::body::nominal_humanoid().unwrap();
    let sinks = Outputs::start(
        &outputs,
        &model.skeleton,
        &hello_for(&model.skeleton, 60.0),
        4,
        std::time::Duration::from_secs(1),
        0,
        &rigtrack::clock::system_clock(),
    )
    .unwrap();
    drop(slave);
    drop(master);
    let pose = rigtrack::body::Pose::zero(&model.skeleton);
    for seq in 0..300u32 {
        let info = PoseInfo {
            seq,
            capture_us: 1_000 * u64::from(seq),
            emit_us: 1_000 * u64::from(seq) + 500,
            status: firmware_host::PoseStatus::Tracked,
            views_used: 4,
            icp_iterations: 3,
            residual: 1.0,
        };
        sinks.send(&pose_record(&pose, &info), None);
        // Slower than the camera rate, so a busy machine cannot starve the JSON writer for the
        // 64 records its queue holds (128 ms): a full queue is not what is tested here.
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let stats: Vec<_> = sinks.sinks().iter().map(|s| s.stats().clone()).collect();
    sinks.close();
    let load = |a: &std::sync::atomic::AtomicU64| a.load(std::sync::atomic::Ordering::Relaxed);
    let dropped = |s: &rigtrack::output::SinkStats| {
        u64::from(s.link_drops.load(std::sync::atomic::Ordering::Relaxed))
            + u64::from(s.queue_drops.load(std::sync::atomic::Ordering::Relaxed))
    };
    assert_eq!(
        load(&stats[0].sent) + dropped(&stats[0]),
        300,
        "the serial sink counts every record"
    );
    // How many a dead pty swallows before its writes fail or time out is the kernel's business
    // (100 of 300 in one run): some, not all, are dropped.
    assert!(
        dropped(&stats[0]) > 0,
        "the dead link dropped records: {:?}",
        stats[0]
    );
    assert_eq!(load(&stats[1].sent), 300, "the JSON sink wrote every pose");
    assert_eq!(dropped(&stats[1]), 0);
    assert_eq!(pose_lines(&jsonl).len(), 300);
}
