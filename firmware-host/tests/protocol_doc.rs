//! PROTOCOL.md is exact: its worked examples are what the encoder produces, and the Python
//! reference decoder printed in it decodes real frames (when python3 is available).

use firmware_host::{encode_frame, Hello, Message, PoseRecord, PoseStatus, MAX_FRAME_LEN};
use std::path::PathBuf;
use std::process::Command;

fn doc() -> String {
    std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("PROTOCOL.md"))
        .expect("PROTOCOL.md")
}

/// The example messages of PROTOCOL.md.
pub fn example_hello() -> Message {
    Message::Hello(Hello {
        protocol_version: 1,
        skeleton_id: 1,
        dof_names_hash: 0xC309_E9F8,
        dof_count: 34,
        nominal_rate_mhz: 60_000,
    })
}

pub fn example_pose() -> Message {
    let mut dofs = heapless::Vec::new();
    let values = [0.5f32, 0.9, -1.0, 0.0, 1.5, 0.0, -0.25];
    for v in values {
        let _ = dofs.push(v);
    }
    Message::Pose(PoseRecord {
        seq: 300,
        capture_us: 5_000_000,
        emit_us: 5_004_200,
        status: PoseStatus::Tracked,
        views_used: 4,
        icp_iterations: 5,
        residual: 1.5,
        root_position: [0.5, 0.9, -1.0],
        root_orientation: [1.0, 0.0, 0.0, 0.0],
        dofs,
    })
}

fn hex(m: &Message) -> String {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(m, &mut buf).unwrap();
    buf[..n]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The hex lines of the fenced block that follows `marker` in the doc.
fn doc_hex(marker: &str) -> String {
    let d = doc();
    let at = d
        .find(marker)
        .unwrap_or_else(|| panic!("PROTOCOL.md lacks {marker}"));
    let block = &d[at..];
    let start = block.find("```text\n").expect("hex block") + 8;
    let end = block[start..].find("```").unwrap() + start;
    block[start..end]
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn the_worked_examples_are_what_the_encoder_writes() {
    println!("hello: {}", hex(&example_hello()));
    println!("pose:  {}", hex(&example_pose()));
    assert_eq!(doc_hex("<!-- example: hello -->"), hex(&example_hello()));
    assert_eq!(doc_hex("<!-- example: pose -->"), hex(&example_pose()));
}

#[test]
fn the_python_reference_decoder_in_the_doc_decodes_real_frames() {
    if Command::new("python3").arg("--version").output().is_err() {
        eprintln!("python3 not available: skipped");
        return;
    }
    let d = doc();
    let start = d.find("```python\n").expect("python block") + 10;
    let end = d[start..].find("```").unwrap() + start;
    let dir = std::env::temp_dir().join(format!("pose-link-doc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("decode.py");
    std::fs::write(&script, &d[start..end]).unwrap();
    let mut stream = Vec::new();
    for m in [example_hello(), example_pose()] {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&m, &mut buf).unwrap();
        stream.extend_from_slice(&buf[..n]);
    }
    // A damaged copy: the decoder must reject it.
    let mut bad = stream.clone();
    let last = bad.len() - 5;
    bad[last] ^= 0x01;
    stream.extend_from_slice(&bad[bad.len() / 2..]);
    let input = dir.join("frames.bin");
    std::fs::write(&input, &stream).unwrap();
    let out = Command::new("python3")
        .arg(&script)
        .arg(&input)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{}",
        text,
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0], "hello version=1 skeleton=1 names_hash=0xc309e9f8 dofs=34 rate_mhz=60000",
        "{text}"
    );
    assert_eq!(lines[1], "pose seq=300 capture_us=5000000 emit_us=5004200 status=TRACKED views=4 iterations=5 residual=1.5 root=(0.5, 0.8999999761581421, -1.0) quat=(1.0, 0.0, 0.0, 0.0) dofs=[0.5, 0.8999999761581421, -1.0, 0.0, 1.5, 0.0, -0.25]", "{text}");
    assert!(
        lines[2..].iter().any(|l| l.starts_with("damaged")),
        "{text}"
    );
}

#[test]
fn the_documented_sizes_and_crc_parameters_hold() {
    let d = doc();
    assert_eq!(firmware_host::MAX_FRAME_LEN, 261);
    assert!(d.contains("The longest valid frame is 261 bytes"));
    assert_eq!(firmware_host::max_frame_len(34), 204);
    assert!(d.contains("at most 204 bytes"));
    let crc = crc::Crc::<u32>::new(&firmware_host::CRC_ALGORITHM);
    assert_eq!(crc.checksum(b"123456789"), 0xE306_9283);
    assert_eq!(firmware_host::CRC_ALGORITHM.poly, 0x1EDC_6F41);
    let names = ["root_tx", "root_ty"];
    let mut h: u32 = 0x811C_9DC5;
    for n in names {
        for b in n.bytes().chain([b'\n']) {
            h = (h ^ b as u32).wrapping_mul(0x0100_0193);
        }
    }
    assert_eq!(firmware_host::dof_names_hash(names), h);
}
