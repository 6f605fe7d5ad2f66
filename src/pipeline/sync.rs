//! The synchronizer: groups frames from all cameras into frame sets by their capture
//! timestamps, within the rig's tolerance. A set is handed out once every camera has either
//! delivered its frame, moved past it (its newest frame is later than the set), stalled, gone
//! or ended, or, in live mode, once the set has waited its deadline; so a slow or stopped
//! camera never holds up the others. All state is fixed-size: nothing allocates per frame.

use super::pool::{FrameSlot, FreeList};
use crate::segment::FrameIn;
use firmware_host::MAX_CAMERAS;

/// Frame sets that may be waiting at once; a newer one beyond this pushes out the oldest.
pub const MAX_PENDING: usize = 8;

/// What one camera has done, as counted by the synchronizer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CameraCounters {
    /// Frames received.
    pub frames: u64,
    /// Frames the camera dropped: gaps in its sequence numbers.
    pub drops: u64,
    /// Frames flagged damaged by the driver or shorter than a frame (skipped).
    pub corrupt: u64,
    /// Frames that came after their frame set had been handed out (skipped).
    pub late: u64,
    /// Handed-out frame sets without this camera's frame.
    pub missing: u64,
    /// Times the camera stopped delivering (a capture timeout).
    pub stalls: u64,
    /// Frames whose sequence number did not rise (a driver bug, or a camera reset).
    pub reordered: u64,
}

impl CameraCounters {
    /// The counters as JSON fields (`frames`, `drops`, `corrupt`, `late`, `missing`, `stalls`,
    /// `reordered`), for the run summary and the capture check.
    pub fn json_fields(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut m = serde_json::Map::new();
        for (key, value) in [
            ("frames", self.frames),
            ("drops", self.drops),
            ("corrupt", self.corrupt),
            ("late", self.late),
            ("missing", self.missing),
            ("stalls", self.stalls),
            ("reordered", self.reordered),
        ] {
            m.insert(key.to_string(), value.into());
        }
        m
    }
}

/// Whether a camera is expected to deliver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Availability {
    /// Delivering.
    Live,
    /// Timed out; sets do not wait for it until it delivers again.
    Stalled,
    /// Failed for good (unplugged); the run goes on without it.
    Gone,
    /// Its stream ended (a recording or simulated motion played out).
    Ended,
}

#[derive(Debug, Clone, Copy)]
struct CameraState {
    availability: Availability,
    last_sequence: Option<u64>,
    newest_us: Option<u64>,
}

/// A group of frames that belong to one instant.
#[derive(Debug)]
pub struct FrameSet {
    /// Capture timestamp of the set's first frame, microseconds.
    pub anchor_us: u64,
    /// Each camera's intact frame, or `None` (dropped, damaged, late, stalled).
    pub frames: [Option<FrameSlot>; MAX_CAMERAS],
    /// When the set's last frame reached the pool, microseconds (monotonic clock).
    pub last_arrival_us: u64,
    /// Spread of the set's capture timestamps (latest − earliest), microseconds.
    pub spread_us: u64,
    first_arrival_us: u64,
    earliest_us: u64,
    latest_us: u64,
    /// Bit c: camera c's frame arrived (intact or not).
    arrived: u32,
    /// Damaged frames, held (not tracked) until the set is released, as intact ones are: a
    /// camera cannot run further ahead of the others than its slots allow, so at full speed
    /// no waiting set is pushed out by one whose frames happen to be damaged.
    damaged: [Option<FrameSlot>; MAX_CAMERAS],
}

impl FrameSet {
    fn new(anchor_us: u64, arrival_us: u64) -> Self {
        FrameSet {
            anchor_us,
            frames: std::array::from_fn(|_| None),
            last_arrival_us: arrival_us,
            spread_us: 0,
            first_arrival_us: arrival_us,
            earliest_us: anchor_us,
            latest_us: anchor_us,
            arrived: 0,
            damaged: std::array::from_fn(|_| None),
        }
    }

    /// The frames as the segmentation stage takes them, per camera.
    pub fn views(&self) -> [Option<FrameIn<'_>>; MAX_CAMERAS] {
        std::array::from_fn(|c| {
            self.frames[c].as_ref().map(|s| FrameIn {
                pixels: s.buf.as_slice(),
                sequence: s.meta.sequence,
                timestamp_us: s.meta.timestamp_us,
            })
        })
    }

    /// Cameras among the first `cameras` without an intact frame.
    pub fn missing(&self, cameras: usize) -> usize {
        self.frames[..cameras.min(MAX_CAMERAS)]
            .iter()
            .filter(|f| f.is_none())
            .count()
    }
}

/// Groups frames into sets. Owns the free lists, so every slot it drops goes back to its camera.
pub struct Synchronizer {
    cameras: usize,
    tolerance_us: u64,
    /// Live mode: a set is handed out at the latest this long after its first frame arrived.
    wait_us: Option<u64>,
    pending: heapless::Vec<FrameSet, MAX_PENDING>,
    state: [CameraState; MAX_CAMERAS],
    counters: [CameraCounters; MAX_CAMERAS],
    last_anchor_us: Option<u64>,
    free: Vec<FreeList>,
    skipped: u64,
}

impl Synchronizer {
    /// A synchronizer for one camera per free list in `free` (at most [`MAX_CAMERAS`]).
    /// `wait_us` is the live-mode deadline; `None` waits for content alone (replay at full
    /// speed, where arrival times mean nothing).
    pub fn new(free: Vec<FreeList>, tolerance_us: u64, wait_us: Option<u64>) -> Self {
        Synchronizer {
            cameras: free.len().min(MAX_CAMERAS),
            tolerance_us,
            wait_us,
            pending: heapless::Vec::new(),
            state: [CameraState {
                availability: Availability::Live,
                last_sequence: None,
                newest_us: None,
            }; MAX_CAMERAS],
            counters: [CameraCounters::default(); MAX_CAMERAS],
            last_anchor_us: None,
            free,
            skipped: 0,
        }
    }

    /// Counters of camera `c`.
    pub fn counters(&self, c: usize) -> CameraCounters {
        self.counters.get(c).copied().unwrap_or_default()
    }

    /// Whether camera `c` is expected to deliver.
    pub fn availability(&self, c: usize) -> Availability {
        self.state
            .get(c)
            .map_or(Availability::Gone, |s| s.availability)
    }

    /// Frame sets passed over: pushed out by newer ones, or skipped to catch up.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Takes camera `c`'s frame.
    pub fn frame(&mut self, c: usize, slot: FrameSlot) {
        if c >= self.cameras {
            return;
        }
        let seq = slot.meta.sequence;
        let ts = slot.meta.timestamp_us;
        let counters = &mut self.counters[c];
        let state = &mut self.state[c];
        counters.frames += 1;
        if let Some(last) = state.last_sequence {
            if seq > last + 1 {
                counters.drops += seq - last - 1;
            } else if seq <= last {
                counters.reordered += 1;
            }
        }
        state.last_sequence = Some(state.last_sequence.map_or(seq, |l| l.max(seq)));
        state.newest_us = Some(state.newest_us.map_or(ts, |n| n.max(ts)));
        if state.availability == Availability::Stalled {
            state.availability = Availability::Live;
        }
        if self
            .last_anchor_us
            .is_some_and(|a| ts <= a.saturating_add(self.tolerance_us))
        {
            counters.late += 1;
            self.free[c].put(slot);
            return;
        }
        let intact = slot.is_intact();
        if !intact {
            counters.corrupt += 1;
        }
        let bit = 1u32 << c;
        let tol = self.tolerance_us;
        let best = self
            .pending
            .iter()
            .enumerate()
            .filter(|(_, s)| s.arrived & bit == 0 && s.anchor_us.abs_diff(ts) <= tol)
            .min_by_key(|(_, s)| s.anchor_us.abs_diff(ts))
            .map(|(i, _)| i);
        let i = match best {
            Some(i) => i,
            None => {
                if self.pending.is_full() {
                    let oldest = self.pending.remove(0);
                    self.skipped += 1;
                    self.release(oldest);
                }
                let at = self.pending.iter().take_while(|s| s.anchor_us < ts).count();
                // Room was made above.
                let _ = self.pending.insert(at, FrameSet::new(ts, slot.arrived_us));
                at
            }
        };
        let set = &mut self.pending[i];
        set.arrived |= bit;
        set.last_arrival_us = set.last_arrival_us.max(slot.arrived_us);
        set.earliest_us = set.earliest_us.min(ts);
        set.latest_us = set.latest_us.max(ts);
        set.spread_us = set.latest_us - set.earliest_us;
        if intact {
            set.frames[c] = Some(slot);
        } else {
            set.damaged[c] = Some(slot);
        }
    }

    /// Camera `c` timed out: sets stop waiting for it until it delivers again.
    pub fn stalled(&mut self, c: usize) {
        if let Some(s) = self.state.get_mut(c) {
            if s.availability == Availability::Live {
                s.availability = Availability::Stalled;
                self.counters[c].stalls += 1;
            }
        }
    }

    /// Camera `c` failed for good.
    pub fn gone(&mut self, c: usize) {
        if let Some(s) = self.state.get_mut(c) {
            s.availability = Availability::Gone;
        }
    }

    /// Camera `c`'s stream ended.
    pub fn ended(&mut self, c: usize) {
        if let Some(s) = self.state.get_mut(c) {
            if s.availability != Availability::Gone {
                s.availability = Availability::Ended;
            }
        }
    }

    /// True when no set is waiting and no camera will deliver any more: none is live, and
    /// any that merely stalled belong to a rig whose other streams ended (a camera that
    /// stopped in a recording or simulation never resumes; live cameras keep being waited
    /// for while they all stall).
    pub fn finished(&self) -> bool {
        let cams = &self.state[..self.cameras];
        self.pending.is_empty()
            && cams.iter().all(|s| s.availability != Availability::Live)
            && cams
                .iter()
                .any(|s| matches!(s.availability, Availability::Gone | Availability::Ended))
    }

    fn ready(&self, set: &FrameSet, now_us: u64) -> bool {
        let expired = self
            .wait_us
            .is_some_and(|w| now_us >= set.first_arrival_us.saturating_add(w));
        expired
            || (0..self.cameras).all(|c| {
                let s = &self.state[c];
                set.arrived & (1 << c) != 0
                    || s.availability != Availability::Live
                    || s.newest_us
                        .is_some_and(|n| n > set.anchor_us.saturating_add(self.tolerance_us))
            })
    }

    /// When the oldest waiting set expires (live mode), microseconds on the monotonic clock.
    pub fn next_deadline_us(&self) -> Option<u64> {
        let w = self.wait_us?;
        self.pending
            .iter()
            .map(|s| s.first_arrival_us.saturating_add(w))
            .min()
    }

    /// The next frame set to track, if one is ready: the oldest (`newest = false`, lossless),
    /// or the newest ready one, passing over every older set (`newest = true`, counted as
    /// skipped) so a tracker that fell behind catches up instead of building latency.
    pub fn next(&mut self, now_us: u64, newest: bool) -> Option<FrameSet> {
        let pick = if newest {
            (0..self.pending.len())
                .rev()
                .find(|&i| self.ready(&self.pending[i], now_us))?
        } else {
            let first = self.pending.first()?;
            if !self.ready(first, now_us) {
                return None;
            }
            0
        };
        for _ in 0..pick {
            let old = self.pending.remove(0);
            self.skipped += 1;
            self.release(old);
        }
        let set = self.pending.remove(0);
        self.last_anchor_us = Some(set.anchor_us);
        for c in 0..self.cameras {
            if set.frames[c].is_none() {
                self.counters[c].missing += 1;
            }
        }
        Some(set)
    }

    /// Gives a set's frames back to their cameras.
    pub fn release(&mut self, mut set: FrameSet) {
        let held = set.frames.iter_mut().zip(set.damaged.iter_mut());
        for (c, (frame, damaged)) in held.enumerate().take(self.cameras) {
            for slot in [frame.take(), damaged.take()].into_iter().flatten() {
                self.free[c].put(slot);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::FrameMeta;

    fn sync(cameras: usize, wait: Option<u64>) -> (Synchronizer, Vec<FreeList>) {
        let lists: Vec<FreeList> = (0..cameras).map(|_| FreeList::new(8, 4)).collect();
        (Synchronizer::new(lists.clone(), 2000, wait), lists)
    }

    fn frame(lists: &[FreeList], c: usize, seq: u64, ts: u64, arrived: u64) -> FrameSlot {
        let mut s = lists[c].take.try_recv().expect("a free slot");
        s.meta = FrameMeta {
            sequence: seq,
            timestamp_us: ts,
            bytes_used: 4,
            error_flag: false,
            monotonic_clock: false,
        };
        s.arrived_us = arrived;
        s
    }

    #[test]
    fn groups_frames_within_the_tolerance() {
        let (mut s, lists) = sync(2, None);
        s.frame(0, frame(&lists, 0, 0, 10_000, 1));
        assert!(s.next(1, false).is_none(), "camera 1 has not delivered");
        s.frame(1, frame(&lists, 1, 0, 11_500, 2));
        let set = s.next(2, false).expect("a complete set");
        assert_eq!(set.missing(2), 0);
        assert_eq!(set.spread_us, 1500);
        assert_eq!(set.last_arrival_us, 2);
        s.release(set);
        assert_eq!(lists[0].take.len(), 8);
        assert_eq!(lists[1].take.len(), 8);
    }

    #[test]
    fn a_sequence_gap_counts_drops_and_the_set_goes_without_it() {
        let (mut s, lists) = sync(2, None);
        s.frame(0, frame(&lists, 0, 0, 0, 0));
        s.frame(1, frame(&lists, 1, 0, 0, 0));
        let set = s.next(0, false).unwrap();
        s.release(set);
        // Camera 1 drops frames 1 and 2.
        s.frame(0, frame(&lists, 0, 1, 16_667, 0));
        s.frame(1, frame(&lists, 1, 3, 50_000, 0));
        let set = s.next(0, false).expect("camera 1 moved past the set");
        assert_eq!(set.anchor_us, 16_667);
        assert!(set.frames[1].is_none());
        s.release(set);
        assert_eq!(s.counters(1).drops, 2);
        assert_eq!(s.counters(1).missing, 1);
        assert_eq!(s.counters(0).drops, 0);
    }

    #[test]
    fn a_stalled_camera_does_not_hold_up_the_others() {
        let (mut s, lists) = sync(3, None);
        s.frame(0, frame(&lists, 0, 0, 0, 0));
        s.frame(1, frame(&lists, 1, 0, 0, 0));
        assert!(s.next(0, false).is_none());
        s.stalled(2);
        let set = s.next(0, false).expect("no waiting for a stalled camera");
        assert_eq!(set.missing(3), 1);
        s.release(set);
        assert_eq!(s.counters(2).stalls, 1);
    }

    #[test]
    fn live_mode_hands_out_a_set_at_its_deadline() {
        let (mut s, lists) = sync(2, Some(5000));
        s.frame(0, frame(&lists, 0, 0, 0, 100));
        assert!(s.next(4000, true).is_none());
        assert_eq!(s.next_deadline_us(), Some(5100));
        let set = s.next(5100, true).expect("expired");
        s.release(set);
    }

    #[test]
    fn newest_skips_older_ready_sets_and_counts_them() {
        let (mut s, lists) = sync(1, None);
        for k in 0..3 {
            s.frame(0, frame(&lists, 0, k, k * 16_667, 0));
        }
        let set = s.next(0, true).unwrap();
        assert_eq!(set.anchor_us, 2 * 16_667);
        assert_eq!(s.skipped(), 2);
        s.release(set);
        assert_eq!(
            lists[0].take.len(),
            8,
            "skipped frames went back to the pool"
        );
    }

    #[test]
    fn damaged_and_late_frames_are_skipped_and_counted() {
        let (mut s, lists) = sync(2, None);
        let mut bad = frame(&lists, 0, 0, 0, 0);
        bad.meta.error_flag = true;
        s.frame(0, bad);
        let mut short = frame(&lists, 1, 0, 0, 0);
        short.meta.bytes_used = 2;
        s.frame(1, short);
        let set = s.next(0, false).expect("both cameras arrived");
        assert_eq!(set.missing(2), 2);
        // Damaged frames keep their slots until the set is released, as intact ones do.
        assert_eq!((lists[0].take.len(), lists[1].take.len()), (7, 7));
        s.release(set);
        assert_eq!((lists[0].take.len(), lists[1].take.len()), (8, 8));
        assert_eq!(s.counters(0).corrupt, 1);
        assert_eq!(s.counters(1).corrupt, 1);
        // A frame for the set already handed out is late.
        s.frame(0, frame(&lists, 0, 1, 1000, 0));
        assert_eq!(s.counters(0).late, 1);
        assert_eq!(lists[0].take.len(), 8);
    }

    /// At full speed a camera whose frames are damaged runs no further ahead than its slots
    /// allow, so it cannot push out a set that waits for a slower camera (that set would go
    /// out without its frames).
    #[test]
    fn damaged_frames_do_not_let_a_camera_push_out_waiting_sets() {
        let (mut s, lists) = sync(2, None);
        let period = 16_667;
        // Camera 0 delivers damaged frames while it has a free slot (at most 20); camera 1
        // none yet.
        let mut sent = 0;
        while !lists[0].take.is_empty() && sent < 20 {
            let mut slot = frame(&lists, 0, sent, sent * period, 0);
            slot.meta.error_flag = true;
            s.frame(0, slot);
            sent += 1;
        }
        assert_eq!(sent, 8, "camera 0 ran out of its 8 slots");
        assert_eq!(s.skipped(), 0, "no waiting set was pushed out");
        // Camera 1 catches up: every set goes out whole (camera 0's frames damaged, not lost).
        for k in 0..sent {
            s.frame(1, frame(&lists, 1, k, k * period, 0));
            let set = s.next(0, false).expect("both cameras arrived");
            assert!(set.frames[1].is_some(), "set {k} has camera 1's frame");
            s.release(set);
        }
        assert_eq!(s.skipped(), 0);
        assert_eq!(s.counters(0).corrupt, 8);
    }

    #[test]
    fn finishes_when_every_camera_ended() {
        let (mut s, lists) = sync(2, None);
        s.frame(0, frame(&lists, 0, 0, 0, 0));
        s.ended(1);
        assert!(!s.finished());
        s.ended(0);
        let set = s.next(0, false).expect("ended cameras are not waited for");
        s.release(set);
        assert!(s.finished());
    }

    #[test]
    fn a_sequence_number_that_does_not_rise_is_counted() {
        let (mut s, lists) = sync(1, None);
        s.frame(0, frame(&lists, 0, 5, 0, 0));
        s.frame(0, frame(&lists, 0, 5, 50_000, 0));
        s.frame(0, frame(&lists, 0, 3, 100_000, 0));
        assert_eq!(s.counters(0).reordered, 2);
        assert_eq!(s.counters(0).drops, 0);
    }

    #[test]
    fn stalled_cameras_alone_do_not_end_the_run_but_do_once_the_rest_ended() {
        let (mut s, _lists) = sync(2, None);
        s.stalled(0);
        s.stalled(1);
        assert!(!s.finished(), "live cameras may come back");
        s.ended(1);
        assert!(s.finished());
    }
}
