//! The pose link end to end over real pseudo-terminal pairs (serialport's `TTYPort::pair`):
//! the tracker's serial sink → pty → the firmware-host decoder, as a controller would see it.

use firmware_host::{
    encode_frame, Decoder, FrameError, Message, PoseRecord, PoseStatus, MAX_FRAME_LEN,
};
use rigtrack::body::{nominal_humanoid, Pose};
use rigtrack::output::jsonl::JsonLines;
use rigtrack::output::serial::SerialLink;
use rigtrack::output::{hello_for, pose_record, PoseInfo, PoseSink};
use serialport::{SerialPort, TTYPort};
use std::io::Read;
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

/// A distinct, exactly representable pose record for sequence number `seq`.
fn record(seq: u32) -> PoseRecord {
    let model = nominal_humanoid().unwrap();
    let mut pose = Pose::zero(&model.skeleton);
    for (k, v) in pose.values_mut().iter_mut().enumerate() {
        *v = ((seq as f64 * 0.37 + k as f64 * 0.11).sin() * 1.5) as f32 as f64;
    }
    let info = PoseInfo {
        seq,
        capture_us: 1_000_000 + seq as u64 * 16_667,
        emit_us: 1_003_000 + seq as u64 * 16_667,
        status: if seq.is_multiple_of(7) {
            PoseStatus::Predicted
        } else {
            PoseStatus::Tracked
        },
        views_used: 4,
        icp_iterations: (seq % 9) as u8,
        residual: (seq % 100) as f32 * 0.03,
    };
    pose_record(&pose, &info)
}

/// What a reader thread decoded: messages and frame errors, in arrival order, and the master
/// end (still open, so the test decides when the device goes away).
type Decoded = (Vec<Message>, Vec<FrameError>, TTYPort);

/// Reads `master` on a thread, decoding frames, until `stop` or `limit` poses.
fn reader(mut master: TTYPort, limit: usize) -> (thread::JoinHandle<Decoded>, mpsc::Sender<()>) {
    let (stop_tx, stop_rx) = mpsc::channel();
    let handle = thread::spawn(move || {
        master.set_timeout(Duration::from_millis(50)).unwrap();
        let mut decoder = Decoder::new();
        let (mut messages, mut errors) = (Vec::new(), Vec::new());
        let mut buf = [0u8; 4096];
        let deadline = Instant::now() + Duration::from_secs(60);
        while Instant::now() < deadline && stop_rx.try_recv().is_err() {
            match master.read(&mut buf) {
                Ok(n) => decoder.feed_all(&buf[..n], |r| match r {
                    Ok(m) => messages.push(m),
                    Err(e) => errors.push(e),
                }),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                // EIO while no process has the other end open yet: wait for the writer.
                Err(_) => thread::sleep(Duration::from_millis(5)),
            }
            if messages
                .iter()
                .filter(|m| matches!(m, Message::Pose(_)))
                .count()
                >= limit
            {
                break;
            }
        }
        (messages, errors, master)
    });
    (handle, stop_tx)
}

fn poses(messages: &[Message]) -> Vec<PoseRecord> {
    messages
        .iter()
        .filter_map(|m| {
            if let Message::Pose(p) = m {
                Some(p.clone())
            } else {
                None
            }
        })
        .collect()
}

#[test]
fn ten_thousand_poses_arrive_bit_exact_and_in_order() {
    let (master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    let path = slave.name().expect("pty name");
    drop(slave);
    let (handle, _stop) = reader(master, 10_000);
    let model = nominal_humanoid().unwrap();
    let hello = hello_for(&model.skeleton, 60.0);
    let sink = PoseSink::start(
        Box::new(SerialLink::open(std::path::Path::new(&path), 921_600).unwrap()),
        hello.clone(),
        16_384,
        Duration::from_secs(1),
    )
    .unwrap();
    for seq in 0..10_000 {
        sink.send(record(seq));
    }
    let (messages, errors, _master) = handle.join().unwrap();
    let stats = sink.stats().clone();
    sink.close();
    assert!(errors.is_empty(), "{errors:?}");
    assert_eq!(messages.first(), Some(&Message::Hello(hello)));
    let got = poses(&messages);
    assert_eq!(got.len(), 10_000);
    for (seq, p) in got.iter().enumerate() {
        let want = record(seq as u32);
        assert_eq!(p, &want, "pose {seq}");
        // Bit-exact, not merely equal.
        assert!(p
            .dofs
            .iter()
            .zip(&want.dofs)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }
    assert_eq!(
        stats.queue_drops.load(std::sync::atomic::Ordering::Relaxed),
        0
    );
}

/// Tiny deterministic generator for the noise injection.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

#[test]
fn garbage_between_and_inside_frames_is_reported_and_intact_frames_survive() {
    let (master, mut slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    let total = 3_000u32;
    let (handle, stop) = reader(master, total as usize);
    let mut rng = Lcg(12345);
    let mut intact = Vec::new();
    let mut damaged = 0usize;
    let mut stream = Vec::new();
    for seq in 0..total {
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&Message::Pose(record(seq)), &mut frame).unwrap();
        let mut bytes = frame[..n].to_vec();
        match rng.next() % 10 {
            // Line noise between frames, ended by an idle 0x00.
            0 | 1 => {
                for _ in 0..(1 + rng.next() % 40) {
                    stream.push((rng.next() % 256) as u8);
                }
                stream.push(0);
                intact.push(seq);
            }
            // A byte inside the frame replaced by another non-zero byte.
            2 => {
                let i = (rng.next() as usize) % (n - 1);
                bytes[i] = if bytes[i] == 0xff { 0x01 } else { bytes[i] + 1 };
                damaged += 1;
            }
            // A random byte inserted inside the frame (a 0x00 splits it in two).
            3 => {
                let i = (rng.next() as usize) % (n - 1);
                bytes.insert(i, (rng.next() % 256) as u8);
                damaged += 1;
            }
            _ => intact.push(seq),
        }
        stream.extend_from_slice(&bytes);
    }
    for chunk in stream.chunks(512) {
        std::io::Write::write_all(&mut slave, chunk).unwrap();
    }
    thread::sleep(Duration::from_millis(300));
    let _ = stop.send(());
    let (messages, errors, _master) = handle.join().unwrap();
    let got = poses(&messages);
    // Every intact frame decoded, in order, and nothing decoded that was not sent.
    let got_seqs: Vec<u32> = got.iter().map(|p| p.seq).collect();
    let intact_decoded: Vec<u32> = got_seqs
        .iter()
        .copied()
        .filter(|s| intact.contains(s))
        .collect();
    assert_eq!(intact_decoded, intact, "intact frames lost or reordered");
    for p in &got {
        assert_eq!(p, &record(p.seq));
    }
    // Every damaged frame reported (a damaged frame decoding cleanly would need a CRC collision).
    let damaged_decoded = got.len() - intact.len();
    assert_eq!(damaged_decoded, 0, "a damaged frame decoded");
    assert!(
        errors.len() >= damaged,
        "{} errors reported for {damaged} damaged frames",
        errors.len()
    );
    assert!(damaged > 300 && intact.len() > 2000);
}

#[test]
fn the_writer_recovers_when_the_port_closes_and_reopens() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("ttyRIG");
    let (master1, slave1) = TTYPort::pair().unwrap();
    std::os::unix::fs::symlink(slave1.name().unwrap(), &link).unwrap();
    drop(slave1);
    let (h1, _s1) = reader(master1, 200);
    let model = nominal_humanoid().unwrap();
    let sink = PoseSink::start(
        Box::new(SerialLink::open(&link, 921_600).unwrap()),
        hello_for(&model.skeleton, 60.0),
        64,
        Duration::from_millis(200),
    )
    .unwrap();
    let mut seq = 0u32;
    let send_for = |sink: &PoseSink, seq: &mut u32, d: Duration| {
        let end = Instant::now() + d;
        while Instant::now() < end {
            sink.send(record(*seq));
            *seq += 1;
            thread::sleep(Duration::from_millis(2));
        }
    };
    send_for(&sink, &mut seq, Duration::from_millis(600));
    let (first, _, master1) = h1.join().unwrap();
    assert!(poses(&first).len() >= 200);
    // The controller's end goes away while poses keep coming. The name goes first, so the
    // freed pty number (which another test may get) is never reached through it.
    std::fs::remove_file(&link).unwrap();
    drop(master1);
    send_for(&sink, &mut seq, Duration::from_millis(300));
    // A new device appears under the same name.
    let (master2, slave2) = TTYPort::pair().unwrap();
    std::os::unix::fs::symlink(slave2.name().unwrap(), &link).unwrap();
    drop(slave2);
    let (h2, _s2) = reader(master2, 100);
    send_for(&sink, &mut seq, Duration::from_millis(3000));
    let (second, errors, _master2) = h2.join().unwrap();
    let stats = sink.stats().clone();
    sink.close();
    assert!(
        matches!(second.first(), Some(Message::Hello(_))),
        "a reconnect starts with Hello: {:?}",
        second.first()
    );
    let resumed = poses(&second);
    assert!(
        resumed.len() >= 100,
        "only {} poses after reconnecting",
        resumed.len()
    );
    assert!(resumed.windows(2).all(|w| w[0].seq < w[1].seq));
    assert!(errors.is_empty(), "{errors:?}");
    assert!(stats.connects.load(std::sync::atomic::Ordering::Relaxed) >= 2);
    assert!(
        stats.link_drops.load(std::sync::atomic::Ordering::Relaxed) > 0,
        "poses sent while down are counted"
    );
}

#[test]
fn a_full_queue_drops_the_oldest_and_counts_it() {
    // A stalled port: the other end (the pty's master) is never read, so once the kernel's
    // buffer is full every write waits out its timeout. The master stays open to the end:
    // closed, its /dev/pts number would be free for another test's pty, and the link would
    // reconnect into that test's stream.
    let (_master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    let path = slave.name().expect("pty name");
    let link = SerialLink::open(std::path::Path::new(&path), 921_600).unwrap();
    drop(slave);
    let model = nominal_humanoid().unwrap();
    let sink = PoseSink::start(
        Box::new(link),
        hello_for(&model.skeleton, 60.0),
        8,
        Duration::from_secs(1),
    )
    .unwrap();
    let start = Instant::now();
    for seq in 0..5_000 {
        sink.send(record(seq));
    }
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "send must never block"
    );
    let stats = sink.stats().clone();
    let closing = Instant::now();
    sink.close();
    assert!(
        closing.elapsed() < Duration::from_secs(2),
        "closing with the link down must not hang"
    );
    let dropped = stats.queue_drops.load(std::sync::atomic::Ordering::Relaxed)
        + stats.link_drops.load(std::sync::atomic::Ordering::Relaxed);
    let sent = stats.sent.load(std::sync::atomic::Ordering::Relaxed);
    assert_eq!(
        dropped as u64 + sent,
        5_000,
        "every record is sent or counted"
    );
    // The kernel takes what fits in its buffer (a few hundred frames); the rest is dropped.
    assert!(
        stats.queue_drops.load(std::sync::atomic::Ordering::Relaxed) > 0 && sent < 5_000,
        "a stalled link drops from its queue: {stats:?}"
    );
}

#[test]
fn a_path_that_is_no_serial_port_is_refused_when_the_link_opens() {
    let dir = tempfile::tempdir().unwrap();
    for path in [dir.path().join("absent"), dir.path().to_path_buf()] {
        let err = SerialLink::open(&path, 921_600)
            .err()
            .unwrap_or_else(|| panic!("{} opened as a serial port", path.display()));
        let text = err.to_string();
        assert!(
            text.contains(&path.display().to_string()) && text.contains("serial port"),
            "the error names the path and what it should be: {text}"
        );
    }
}

#[test]
fn json_lines_carry_the_same_fields() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("poses.jsonl");
    let model = nominal_humanoid().unwrap();
    let sink = PoseSink::start(
        Box::new(JsonLines::file(&path).unwrap()),
        hello_for(&model.skeleton, 60.0),
        64,
        Duration::from_secs(10),
    )
    .unwrap();
    for seq in 0..3 {
        sink.send(record(seq));
    }
    sink.close();
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines[0]["type"], "hello");
    assert_eq!(lines[0]["dof_count"], 34);
    assert_eq!(lines.len(), 4);
    let p = &lines[3];
    assert_eq!(p["type"], "pose");
    assert_eq!(p["seq"], 2);
    for key in [
        "capture_us",
        "emit_us",
        "status",
        "views_used",
        "icp_iterations",
        "residual",
        "root_position",
        "root_orientation",
        "dofs",
    ] {
        assert!(p.get(key).is_some(), "missing {key}");
    }
    assert_eq!(p["dofs"].as_array().unwrap().len(), 34);
}

#[test]
fn a_nan_pose_is_never_sent_as_such() {
    let model = nominal_humanoid().unwrap();
    let mut pose = Pose::zero(&model.skeleton);
    pose.values_mut()[9] = f64::NAN;
    let info = PoseInfo {
        seq: 1,
        capture_us: 0,
        emit_us: 0,
        status: PoseStatus::Tracked,
        views_used: 4,
        icp_iterations: 3,
        residual: 0.5,
    };
    let r = pose_record(&pose, &info);
    assert_eq!(r.status, PoseStatus::Lost);
    assert!(r.dofs.iter().all(|v| v.is_finite()));
}

#[test]
fn the_protocol_documents_this_skeleton() {
    let model = nominal_humanoid().unwrap();
    let hello = hello_for(&model.skeleton, 60.0);
    assert_eq!(hello.dof_count as usize, firmware_host::HUMANOID_DOF_COUNT);
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/firmware-host/PROTOCOL.md"
    ))
    .unwrap();
    // The worked Hello example is the real Hello of the default skeleton.
    assert!(
        doc.contains(&format!("names hash {:#010X}", hello.dof_names_hash).replace("0X", "0x")),
        "hash {:#010x}",
        hello.dof_names_hash
    );
    // The DoF list in the document is the skeleton's, in order.
    let start = doc.find("`root_tx").expect("the DoF list") + 1;
    let end = doc[start..].find('`').unwrap() + start;
    let listed: Vec<&str> = doc[start..end].split_whitespace().collect();
    assert_eq!(
        listed,
        model
            .skeleton
            .dof_names()
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>()
    );
}

#[test]
fn status_follows_the_run_clock_not_the_wall() {
    // On a simulated clock that stands still, no Status is due however long the wall waits;
    // each second the clock is moved on brings one, stamped with the clock's uptime.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("status.jsonl");
    let clock = std::sync::Arc::new(rigtrack::clock::SimulatedClock::new(5_000_000));
    let shared: rigtrack::clock::SharedClock = clock.clone();
    let model = nominal_humanoid().unwrap();
    let sink = PoseSink::start_with_priority(
        Box::new(JsonLines::file(&path).unwrap()),
        hello_for(&model.skeleton, 60.0),
        64,
        Duration::from_secs(1),
        0,
        &shared,
    )
    .unwrap();
    let statuses = || {
        std::fs::read_to_string(&path)
            .unwrap_or_default()
            .lines()
            .filter(|l| l.contains("\"type\":\"status\""))
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["uptime_ms"].clone())
            .collect::<Vec<_>>()
    };
    let wait_for = |n: usize| {
        let until = Instant::now() + Duration::from_secs(5);
        // Each record makes the writer flush, so what it wrote is in the file.
        let mut seq = 0;
        while statuses().len() < n && Instant::now() < until {
            sink.send(record(seq));
            seq += 1;
            std::thread::sleep(Duration::from_millis(30));
        }
    };
    wait_for(1);
    assert!(statuses().is_empty(), "no Status before the clock moved");
    clock.advance_us(1_000_000);
    wait_for(1);
    clock.advance_us(1_000_000);
    wait_for(2);
    sink.close();
    assert_eq!(
        statuses(),
        vec![serde_json::json!(1000), serde_json::json!(2000)]
    );
}
