//! The frame pool: every frame buffer of a run, allocated at start-up. Each camera owns a few
//! slots that circulate between its capture thread (which fills them), the synchronizer (which
//! groups them into frame sets) and the tracker (which reads them), and back through the
//! camera's free list. Moving a slot moves only its header, so no frame is ever copied or
//! allocated while the loop runs.

use crate::capture::FrameMeta;
use crossbeam_channel::{Receiver, Sender};

/// Slots per camera: one being filled, one waiting in a frame set, one being tracked, and one
/// spare so a capture thread never waits on a tracker that is skipping ahead.
pub const SLOTS_PER_CAMERA: usize = 4;

/// One frame buffer with what came with its last frame.
#[derive(Debug)]
pub struct FrameSlot {
    /// Frame bytes, sized for the camera's format once.
    pub buf: Vec<u8>,
    /// The frame's metadata from the driver.
    pub meta: FrameMeta,
    /// When the frame reached the pool, microseconds on the run's clock (monotonic).
    pub arrived_us: u64,
}

impl FrameSlot {
    /// An empty slot of `bytes` bytes.
    pub fn new(bytes: usize) -> Self {
        FrameSlot {
            buf: vec![0; bytes],
            meta: FrameMeta {
                sequence: 0,
                timestamp_us: 0,
                bytes_used: 0,
                error_flag: false,
                monotonic_clock: false,
            },
            arrived_us: 0,
        }
    }

    /// True when the frame is whole and not flagged damaged by the driver.
    pub fn is_intact(&self) -> bool {
        !self.meta.error_flag && self.meta.bytes_used >= self.buf.len()
    }
}

/// One camera's free list: a bounded channel pre-filled with its slots.
#[derive(Debug, Clone)]
pub struct FreeList {
    /// Where used slots go back.
    pub give: Sender<FrameSlot>,
    /// Where the capture thread takes an empty slot.
    pub take: Receiver<FrameSlot>,
}

impl FreeList {
    /// A free list holding `slots` slots of `bytes` bytes each.
    pub fn new(slots: usize, bytes: usize) -> Self {
        let (give, take) = crossbeam_channel::bounded(slots);
        for _ in 0..slots {
            // The channel has room for exactly `slots` slots.
            let _ = give.try_send(FrameSlot::new(bytes));
        }
        FreeList { give, take }
    }

    /// Returns a slot (never blocks: a camera's slots never outnumber its list's room).
    pub fn put(&self, slot: FrameSlot) {
        let _ = self.give.try_send(slot);
    }
}
