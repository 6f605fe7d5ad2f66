//! Framing: postcard bytes, then CRC-32C (little-endian), COBS-encoded, ended by 0x00; and a
//! streaming decoder with a fixed buffer that resynchronises after garbage.

use crate::message::{Message, PoseRecord, MAX_CAMERAS, MAX_DOF};
use crc::{Crc, CRC_32_ISCSI};
use postcard::experimental::max_size::MaxSize;

/// The frame checksum: CRC-32C (Castagnoli; poly 0x1EDC6F41 reflected, init and xorout
/// 0xFFFFFFFF). Chosen over CRC-32 (IEEE) because it keeps Hamming distance 6 for messages up
/// to 5243 bits, beyond our largest frame, where CRC-32 drops to 5 above 268 bits (Koopman's
/// tables); ARMv8 and SSE4.2 compute it in hardware, and a 1 KiB table does on a Cortex-M.
pub const CRC_ALGORITHM: crc::Algorithm<u32> = CRC_32_ISCSI;
const CRC: Crc<u32> = Crc::<u32>::new(&CRC_ALGORITHM);

/// Postcard bytes of a Pose message besides its values, at their longest (the message's tag,
/// every fixed field, the values' length as a one-byte varint), derived from the message
/// definitions so that it cannot drift from them.
const POSE_FIXED_PAYLOAD: usize = 1 + PoseRecord::POSTCARD_MAX_SIZE
    - <heapless::Vec<f32, MAX_DOF> as MaxSize>::POSTCARD_MAX_SIZE
    + 1;

/// Largest postcard payload: a Pose with [`MAX_DOF`] values or a Status with [`MAX_CAMERAS`]
/// cameras, whichever message is longer.
const MAX_PAYLOAD: usize = Message::POSTCARD_MAX_SIZE;

// The values' length is one varint byte only while MAX_DOF fits in seven bits.
const _: () = assert!(MAX_DOF < 128 && MAX_CAMERAS < 128);

/// Bytes on the wire for a payload of `payload` bytes: CRC, COBS overhead (one byte per 254,
/// plus one), the 0x00 delimiter.
const fn wire_len(payload: usize) -> usize {
    let raw = payload + 4;
    raw + raw / 254 + 1 + 1
}

/// Longest frame on the wire, delimiter included.
pub const MAX_FRAME_LEN: usize = wire_len(MAX_PAYLOAD);

/// Longest Pose frame with `dof_count` values on the wire, delimiter included (for link
/// budgets: bytes × rate × 10 bits per byte must fit the baud rate).
pub const fn max_frame_len(dof_count: usize) -> usize {
    wire_len(POSE_FIXED_PAYLOAD + 4 * dof_count)
}

/// Why a message could not be framed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The output buffer is smaller than the frame.
    BufferTooSmall,
    /// A Pose with a NaN or infinite value, which the protocol forbids.
    NotFinite,
}

/// Why bytes between two delimiters were not a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// More than [`MAX_FRAME_LEN`] bytes without a delimiter; they were discarded.
    TooLong,
    /// Not valid COBS.
    Cobs,
    /// Fewer bytes than a checksum plus a message tag.
    TooShort,
    /// The checksum does not match.
    Crc {
        /// Checksum carried by the frame.
        received: u32,
        /// Checksum of the frame's payload.
        computed: u32,
    },
    /// The checksum matches but the payload is not a message of this protocol version.
    Malformed,
    /// A well-formed Pose carrying a NaN or infinite value, which the protocol forbids.
    NotFinite,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameError::TooLong => write!(
                f,
                "frame longer than {MAX_FRAME_LEN} bytes without a delimiter"
            ),
            FrameError::Cobs => write!(f, "invalid COBS encoding"),
            FrameError::TooShort => write!(f, "frame too short"),
            FrameError::Crc { received, computed } => {
                write!(
                    f,
                    "CRC mismatch (frame says {received:#010x}, payload gives {computed:#010x})"
                )
            }
            FrameError::Malformed => write!(
                f,
                "checksum correct but not a message of protocol version 1"
            ),
            FrameError::NotFinite => write!(
                f,
                "a pose with a NaN or infinite value (the protocol forbids them)"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for FrameError {}

/// Writes one frame for `message` into `out` and returns its length (delimiter included).
pub fn encode_frame(message: &Message, out: &mut [u8]) -> Result<usize, EncodeError> {
    if matches!(message, Message::Pose(p) if !p.is_finite()) {
        return Err(EncodeError::NotFinite);
    }
    let mut raw = [0u8; MAX_PAYLOAD + 4];
    let used = postcard::to_slice(message, &mut raw[..MAX_PAYLOAD])
        .map_err(|_| EncodeError::BufferTooSmall)?
        .len();
    let crc = CRC.checksum(&raw[..used]);
    raw[used..used + 4].copy_from_slice(&crc.to_le_bytes());
    let n = cobs::try_encode(&raw[..used + 4], out).map_err(|_| EncodeError::BufferTooSmall)?;
    if n >= out.len() {
        return Err(EncodeError::BufferTooSmall);
    }
    out[n] = 0;
    Ok(n + 1)
}

/// A streaming decoder: feed it bytes as they arrive; it yields a message or an error for
/// every delimited frame. Memory is fixed ([`MAX_FRAME_LEN`] bytes); it never panics.
pub struct Decoder {
    buf: [u8; MAX_FRAME_LEN],
    len: usize,
    overflowed: bool,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        Decoder {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            overflowed: false,
        }
    }

    /// Feeds one byte. Returns `Some` when the byte ended a frame (a delimiter after at least
    /// one byte), with the message or why the frame was unusable.
    pub fn feed(&mut self, byte: u8) -> Option<Result<Message, FrameError>> {
        if byte != 0 {
            if self.len < self.buf.len() {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                self.overflowed = true;
            }
            return None;
        }
        let (len, overflowed) = (self.len, self.overflowed);
        self.len = 0;
        self.overflowed = false;
        if overflowed {
            return Some(Err(FrameError::TooLong));
        }
        if len == 0 {
            // Back-to-back delimiters: an idle line, not a frame.
            return None;
        }
        Some(decode_payload(&mut self.buf[..len]))
    }

    /// Feeds a slice, calling `on_frame` for each completed frame.
    pub fn feed_all(
        &mut self,
        bytes: &[u8],
        mut on_frame: impl FnMut(Result<Message, FrameError>),
    ) {
        for &b in bytes {
            if let Some(r) = self.feed(b) {
                on_frame(r);
            }
        }
    }
}

fn decode_payload(encoded: &mut [u8]) -> Result<Message, FrameError> {
    let n = cobs::decode_in_place(encoded).map_err(|_| FrameError::Cobs)?;
    if n < 5 {
        return Err(FrameError::TooShort);
    }
    let (payload, tail) = encoded[..n].split_at(n - 4);
    let received = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
    let computed = CRC.checksum(payload);
    if received != computed {
        return Err(FrameError::Crc { received, computed });
    }
    match postcard::take_from_bytes::<Message>(payload) {
        Ok((Message::Pose(p), [])) if !p.is_finite() => Err(FrameError::NotFinite),
        Ok((m, [])) => Ok(m),
        _ => Err(FrameError::Malformed),
    }
}

const _: () = assert!(MAX_CAMERAS <= 255 && MAX_DOF <= 127);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::*;

    fn pose(seq: u32) -> Message {
        let mut dofs = heapless::Vec::new();
        for i in 0..34 {
            let _ = dofs.push(i as f32 * 0.1 - 1.0);
        }
        Message::Pose(PoseRecord {
            seq,
            capture_us: 1_000_000 + seq as u64 * 16_667,
            emit_us: 1_004_000 + seq as u64 * 16_667,
            status: PoseStatus::Tracked,
            views_used: 4,
            icp_iterations: 6,
            residual: 1.25,
            root_position: [0.5, 0.9, -1.0],
            root_orientation: [1.0, 0.0, 0.0, 0.0],
            dofs,
        })
    }

    #[test]
    fn round_trip_and_size_bound() {
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&pose(7), &mut out).unwrap();
        assert!(n <= max_frame_len(34), "{n} > {}", max_frame_len(34));
        assert_eq!(out[n - 1], 0);
        assert!(out[..n - 1].iter().all(|&b| b != 0));
        let mut d = Decoder::new();
        let mut got = None;
        d.feed_all(&out[..n], |r| got = Some(r));
        assert_eq!(got, Some(Ok(pose(7))));
    }

    #[test]
    fn a_flipped_bit_is_a_crc_error_and_the_next_frame_decodes() {
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&pose(1), &mut out).unwrap();
        let mut stream = [0u8; 2 * MAX_FRAME_LEN];
        stream[..n].copy_from_slice(&out[..n]);
        stream[n..2 * n].copy_from_slice(&out[..n]);
        stream[20] ^= 0x10;
        let mut results = heapless::Vec::<Result<Message, FrameError>, 4>::new();
        Decoder::new().feed_all(&stream[..2 * n], |r| {
            let _ = results.push(r);
        });
        assert!(matches!(
            results[0],
            Err(FrameError::Crc { .. }) | Err(FrameError::Cobs)
        ));
        assert_eq!(results[1], Ok(pose(1)));
    }

    #[test]
    fn a_pose_with_nan_is_refused_on_both_ends() {
        let Message::Pose(mut bad) = pose(3) else {
            unreachable!()
        };
        bad.dofs[5] = f32::NAN;
        let mut out = [0u8; MAX_FRAME_LEN];
        assert_eq!(
            encode_frame(&Message::Pose(bad.clone()), &mut out),
            Err(EncodeError::NotFinite)
        );
        // Framed by hand (as a faulty sender would) it decodes as damaged, not as a pose.
        let mut raw = [0u8; MAX_PAYLOAD + 4];
        let used = postcard::to_slice(&Message::Pose(bad), &mut raw[..MAX_PAYLOAD])
            .unwrap()
            .len();
        let crc = CRC.checksum(&raw[..used]);
        raw[used..used + 4].copy_from_slice(&crc.to_le_bytes());
        let n = cobs::try_encode(&raw[..used + 4], &mut out).unwrap();
        let mut got = None;
        Decoder::new().feed_all(&out[..n], |_| {});
        let mut d = Decoder::new();
        d.feed_all(&out[..n], |r| got = Some(r));
        assert_eq!(d.feed(0), Some(Err(FrameError::NotFinite)));
        assert_eq!(got, None, "no delimiter yet, no frame");
    }
}
