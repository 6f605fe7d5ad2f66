//! Arbitrary bytes never panic the decoder and never grow its memory; valid frames embedded in
//! arbitrary noise still decode when delimited.

use firmware_host::{
    encode_frame, Decoder, Message, PoseRecord, PoseStatus, Status, MAX_FRAME_LEN,
};
use proptest::prelude::*;

fn pose(seq: u32, n: usize) -> Message {
    let mut dofs = heapless::Vec::new();
    for i in 0..n {
        let _ = dofs.push(i as f32 * 0.25 - 3.0);
    }
    Message::Pose(PoseRecord {
        seq,
        capture_us: seq as u64 * 1000,
        emit_us: seq as u64 * 1000 + 7,
        status: PoseStatus::Degraded,
        views_used: 3,
        icp_iterations: 8,
        residual: 0.75,
        root_position: [1.0, 2.0, 3.0],
        root_orientation: [0.5, 0.5, 0.5, 0.5],
        dofs,
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let mut d = Decoder::new();
        let mut frames = 0usize;
        d.feed_all(&bytes, |_| frames += 1);
        // At most one result per delimiter.
        prop_assert!(frames <= bytes.iter().filter(|&&b| b == 0).count());
    }

    #[test]
    fn frames_survive_delimited_noise(noise in proptest::collection::vec(any::<u8>(), 0..300), seq in any::<u32>(), n in 0usize..48) {
        let msg = pose(seq, n);
        let mut frame = [0u8; MAX_FRAME_LEN];
        let len = encode_frame(&msg, &mut frame).unwrap();
        let mut stream = noise.clone();
        stream.push(0);
        stream.extend_from_slice(&frame[..len]);
        stream.extend_from_slice(&noise);
        let mut decoded = Vec::new();
        Decoder::new().feed_all(&stream, |r| if let Ok(m) = r { decoded.push(m) });
        prop_assert!(decoded.contains(&msg));
    }
}

#[test]
fn memory_is_fixed_and_long_garbage_is_reported_once() {
    assert!(std::mem::size_of::<Decoder>() <= MAX_FRAME_LEN + 32);
    let mut d = Decoder::new();
    let mut errors = 0;
    let junk = vec![0x55u8; 1 << 20];
    d.feed_all(&junk, |_| errors += 1);
    assert_eq!(errors, 0, "no delimiter yet, nothing reported");
    d.feed_all(&[0], |r| {
        assert_eq!(r, Err(firmware_host::FrameError::TooLong));
        errors += 1;
    });
    assert_eq!(errors, 1);
    // And the decoder is usable again.
    let msg = Message::Status(Status {
        uptime_ms: 5,
        queue_drops: 1,
        link_drops: 2,
        camera_drops: heapless::Vec::from_slice(&[0, 3]).unwrap(),
    });
    let mut frame = [0u8; MAX_FRAME_LEN];
    let len = encode_frame(&msg, &mut frame).unwrap();
    let mut got = None;
    d.feed_all(&frame[..len], |r| got = Some(r));
    assert_eq!(got, Some(Ok(msg)));
}
