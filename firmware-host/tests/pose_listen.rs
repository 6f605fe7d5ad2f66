//! pose-listen as a controller bring-up tool: run the real binary on one end of a real
//! pseudo-terminal pair and feed frames into the other, with a sequence gap and a damaged frame.

use firmware_host::{encode_frame, Hello, Message, PoseRecord, PoseStatus, MAX_FRAME_LEN};
use serialport::{SerialPort, TTYPort};
use std::io::Write;
use std::process::{Command, Stdio};
use std::time::Duration;

fn frame(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(m, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn pose(seq: u32) -> Message {
    let mut dofs = heapless::Vec::new();
    for i in 0..34 {
        let _ = dofs.push(i as f32 * 0.01);
    }
    Message::Pose(PoseRecord {
        seq,
        capture_us: 1_000_000 + seq as u64 * 16_667,
        emit_us: 1_002_500 + seq as u64 * 16_667,
        status: PoseStatus::Tracked,
        views_used: 4,
        icp_iterations: 6,
        residual: 0.8,
        root_position: [0.1, 0.9, 0.2],
        root_orientation: [1.0, 0.0, 0.0, 0.0],
        dofs,
    })
}

/// pose-listen on `path`, printing JSON lines, stopping after 50 poses or 10 s of silence.
fn listen_for_50(path: &str) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_pose-listen"))
        .args([
            "--port",
            path,
            "--json",
            "--count",
            "50",
            "--idle-timeout",
            "10",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("pose-listen starts")
}

#[test]
fn pose_listen_reports_poses_gaps_and_damage() {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    let path = slave.name().unwrap();
    let child = listen_for_50(&path);
    std::thread::sleep(Duration::from_millis(400));
    let hello = Message::Hello(Hello {
        protocol_version: 1,
        skeleton_id: 1,
        dof_names_hash: 7,
        dof_count: 34,
        nominal_rate_mhz: 60_000,
    });
    let mut stream = frame(&hello);
    for seq in (0..53).filter(|s| !(10..=12).contains(s)) {
        let mut f = frame(&pose(seq));
        if seq == 20 {
            // A damaged copy goes out first; the intact frame follows.
            let mut bad = f.clone();
            bad[30] ^= 0x04;
            stream.extend_from_slice(&bad);
        }
        stream.append(&mut f);
    }
    master.write_all(&stream).unwrap();
    master.flush().unwrap();
    let out = child.wait_with_output().unwrap();
    drop(slave);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines[0]["type"], "hello");
    let seqs: Vec<u64> = lines
        .iter()
        .filter(|l| l["type"] == "pose")
        .map(|l| l["seq"].as_u64().unwrap())
        .collect();
    assert_eq!(seqs.len(), 50);
    assert_eq!(seqs[..11], [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 13]);
    assert!(
        stderr.contains("gap: 3 pose(s) missing before seq 13"),
        "{stderr}"
    );
    assert!(stderr.contains("damaged frame:"), "{stderr}");
    assert!(stderr.contains("received 50 poses"), "{stderr}");
    assert!(
        stderr.contains("1 gap(s) with 3 pose(s) missing, 1 damaged frame(s)"),
        "{stderr}"
    );
}

#[test]
fn pose_listen_stops_when_its_reader_goes_away() {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    let path = slave.name().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_pose-listen"))
        .args(["--port", &path, "--json", "--idle-timeout", "30"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("pose-listen starts");
    // The reader of its output closes at once (like `pose-listen ... | head -1` finishing).
    drop(child.stdout.take());
    std::thread::sleep(Duration::from_millis(400));
    let started = std::time::Instant::now();
    for seq in 0..20 {
        master.write_all(&frame(&pose(seq))).unwrap();
    }
    master.flush().unwrap();
    let out = child.wait_with_output().unwrap();
    drop(slave);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "kept listening after its reader was gone: {stderr}"
    );
    assert!(stderr.contains("output closed"), "{stderr}");
    assert!(out.status.success(), "{stderr}");
}

/// A frame around any message, NaN included, as a faulty sender would write it (the encoder
/// refuses a NaN pose).
fn raw_frame(m: &Message) -> Vec<u8> {
    let mut raw = [0u8; MAX_FRAME_LEN];
    let used = postcard::to_slice(m, &mut raw).unwrap().len();
    let crc = crc::Crc::<u32>::new(&firmware_host::CRC_ALGORITHM).checksum(&raw[..used]);
    raw[used..used + 4].copy_from_slice(&crc.to_le_bytes());
    let mut out = [0u8; MAX_FRAME_LEN + 8];
    let n = cobs::try_encode(&raw[..used + 4], &mut out).unwrap();
    let mut framed = out[..n].to_vec();
    framed.push(0);
    framed
}

#[test]
fn pose_listen_tells_a_restart_a_foreign_version_and_a_nan_apart() {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    let path = slave.name().unwrap();
    let child = listen_for_50(&path);
    std::thread::sleep(Duration::from_millis(400));
    let hello = |version| {
        Message::Hello(Hello {
            protocol_version: version,
            skeleton_id: 1,
            dof_names_hash: 7,
            dof_count: 34,
            nominal_rate_mhz: 60_000,
        })
    };
    let mut stream = frame(&hello(1));
    (0..30).for_each(|s| stream.extend(frame(&pose(s))));
    // The tracker restarts: a Hello, then the sequence from 0 again.
    stream.extend(frame(&hello(1)));
    (0..10).for_each(|s| stream.extend(frame(&pose(s))));
    // A NaN on the wire with a correct checksum: damaged, not a pose.
    let Message::Pose(mut nan) = pose(10) else {
        unreachable!()
    };
    nan.dofs[3] = f32::NAN;
    stream.extend(raw_frame(&Message::Pose(nan)));
    // A sender of another protocol version: its poses are refused.
    stream.extend(frame(&hello(2)));
    (11..16).for_each(|s| stream.extend(frame(&pose(s))));
    // Version 1 again, continuing after the NaN pose.
    stream.extend(frame(&hello(1)));
    (11..21).for_each(|s| stream.extend(frame(&pose(s))));
    master.write_all(&stream).unwrap();
    master.flush().unwrap();
    let out = child.wait_with_output().unwrap();
    drop(slave);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let seqs: Vec<u64> = stdout
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|l| l["type"] == "pose")
        .map(|l| l["seq"].as_u64().unwrap())
        .collect();
    assert_eq!(seqs.len(), 50, "{stderr}");
    assert_eq!(seqs[30..41], [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11]);
    assert!(
        stderr.contains("restart: the sequence went from 29 back to 0 after a Hello"),
        "{stderr}"
    );
    assert!(stderr.contains("protocol version 2"), "{stderr}");
    assert!(stderr.contains("NaN or infinite"), "{stderr}");
    assert!(
        stderr.contains(
            "1 gap(s) with 1 pose(s) missing, 1 damaged frame(s), 1 restart(s), 5 refused pose(s)"
        ),
        "{stderr}"
    );
    assert!(!stderr.contains("4294967"), "no wrapped count: {stderr}");
}
