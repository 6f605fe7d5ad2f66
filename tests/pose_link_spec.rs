//! The pose link of a real run, decoded as a new user would: `rigtrack run` writes to one end of
//! a real pseudo-terminal pair, and the Python decoder printed in `firmware-host/PROTOCOL.md`
//! (the spec's own, not our Rust decoder) reads the bytes from the other. What the spec
//! promises must hold on the wire: capture and emit times on one clock, one `camera_drops`
//! entry per camera of the rig, a Hello at least once a second, and no TRACKED pose that no
//! ICP iteration produced.

mod common;

use serialport::{SerialPort, TTYPort};
use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The reference decoder's source, from the fenced Python block of PROTOCOL.md.
fn reference_decoder() -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("firmware-host/PROTOCOL.md");
    let doc = std::fs::read_to_string(&path).expect("PROTOCOL.md");
    let start = doc.find("```python\n").expect("a python block") + 10;
    let end = doc[start..].find("```").expect("its end") + start;
    doc[start..end].to_string()
}

/// `key=value` of a decoder line, as an integer.
fn field(line: &str, key: &str) -> Option<i64> {
    let at = line.find(&format!(" {key}="))? + key.len() + 2;
    let value: String = line[at..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '-')
        .collect();
    value.parse().ok()
}

/// The `camera_drops=[...]` list of a status line.
fn camera_drops(line: &str) -> Vec<u64> {
    let at = line.find("camera_drops=[").expect("camera_drops") + 14;
    let end = line[at..].find(']').expect("list end") + at;
    line[at..end]
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse().expect("a count"))
        .collect()
}

#[test]
fn a_run_decoded_from_the_spec_alone_keeps_its_promises() {
    if Command::new("python3").arg("--version").output().is_err() {
        eprintln!("python3 not available: skipped (CI installs it)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("decode.py");
    std::fs::write(&script, reference_decoder()).unwrap();

    let (mut master, slave) = TTYPort::pair().expect("a pty pair");
    let path = slave.name().expect("the pty's name");
    master.set_timeout(Duration::from_millis(100)).unwrap();
    // Everything the link writes, read off the master while the run goes on (a pty whose
    // master is not read fills up and the link would count drops).
    let done = Arc::new(AtomicBool::new(false));
    let reader = {
        let done = Arc::clone(&done);
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            let mut buf = [0u8; 4096];
            let mut idle_since_done = None;
            loop {
                match master.read(&mut buf) {
                    Ok(n) if n > 0 => bytes.extend_from_slice(&buf[..n]),
                    _ => {
                        if done.load(Ordering::Acquire) {
                            // The run has ended: collect what is left, then stop.
                            let t = *idle_since_done.get_or_insert_with(Instant::now);
                            if t.elapsed() > Duration::from_millis(300) {
                                break;
                            }
                        }
                    }
                }
            }
            bytes
        })
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_rigtrack"))
        .args(["run", "--frames", "300", "--output"])
        .arg(format!("serial:{path}@921600"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rigtrack runs");
    let Some(status) = common::wait_within(&mut child, Duration::from_secs(120)) else {
        done.store(true, Ordering::Release);
        panic!("the run did not end within 120 s");
    };
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut stderr);
    }
    done.store(true, Ordering::Release);
    let bytes = reader.join().unwrap();
    drop(slave);
    assert!(status.success(), "{stderr}");

    let capture = dir.path().join("link.bin");
    std::fs::write(&capture, &bytes).unwrap();
    let out = Command::new("python3")
        .arg(&script)
        .arg(&capture)
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();

    let damaged = lines.iter().filter(|l| l.starts_with("damaged")).count();
    assert_eq!(damaged, 0, "a clean pty carries no damaged frame:\n{text}");
    let poses: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| l.starts_with("pose "))
        .collect();
    assert_eq!(poses.len(), 300, "every frame set's pose arrives");

    // One clock: every pose was emitted after its frame set was captured, and soon after;
    // one pose per frame set, so capture times only rise.
    let mut last_capture = i64::MIN;
    for p in &poses {
        let (capture, emit) = (
            field(p, "capture_us").unwrap(),
            field(p, "emit_us").unwrap(),
        );
        assert!(capture > last_capture, "capture_us went back: {p}");
        last_capture = capture;
        let latency = emit - capture;
        assert!(
            (0..100_000).contains(&latency),
            "emit − capture = {latency} µs in {p}"
        );
    }

    // Status reports the rig's four cameras, in rig order.
    let statuses: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| l.starts_with("status "))
        .collect();
    assert!(!statuses.is_empty(), "a Status at least:\n{text}");
    for s in &statuses {
        assert_eq!(camera_drops(s).len(), 4, "{s}");
    }

    // Hello first, then again at least once a second: never more than 66 poses (1.1 s at the
    // rig's 60 fps) without one, and just before every Status.
    assert!(lines[0].starts_with("hello "), "{}", lines[0]);
    let mut since_hello = 0;
    for (k, l) in lines.iter().enumerate() {
        if l.starts_with("hello ") {
            since_hello = 0;
        } else if l.starts_with("pose ") {
            since_hello += 1;
            assert!(
                since_hello <= 66,
                "{since_hello} poses without a Hello at line {k}"
            );
        } else if l.starts_with("status ") {
            assert!(
                lines[k - 1].starts_with("hello "),
                "Hello before Status: {}",
                lines[k - 1]
            );
        }
    }

    // A TRACKED or DEGRADED pose is a measurement: some ICP iteration produced it. (How many
    // sets are DEGRADED depends on the machine: a debug build is cut by the time budget.)
    let fitted: Vec<&&str> = poses
        .iter()
        .filter(|p| p.contains("status=TRACKED") || p.contains("status=DEGRADED"))
        .collect();
    assert!(
        fitted.len() > 200,
        "the run tracks: {} fitted",
        fitted.len()
    );
    assert!(
        fitted.iter().any(|p| p.contains("status=TRACKED")),
        "some TRACKED pose to check"
    );
    for p in fitted {
        assert!(
            field(p, "iterations").unwrap() > 0,
            "fitted with no iteration: {p}"
        );
    }
}
