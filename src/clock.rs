//! Time, from one interface: [`Clock`]. Capture pacing, the synchroniser's deadlines, the
//! tracker's time budget and the sinks' Status period and latency all read the run's clock,
//! so a replay or a test can put a [`SimulatedClock`] in place of the [`MonotonicClock`]
//! (CLOCK_MONOTONIC, the clock V4L2 stamps buffers with, so capture and emit times in pose
//! records compare with camera timestamps).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// A monotonic time line in microseconds.
pub trait Clock: Send + Sync + std::fmt::Debug {
    /// Now, microseconds; never less than an earlier reading.
    fn now_us(&self) -> u64;
    /// Blocks the calling thread until [`now_us`](Self::now_us) reaches `t_us` (returns at
    /// once when it already has).
    fn sleep_until_us(&self, t_us: u64);
}

/// A clock shared by every thread of a run.
pub type SharedClock = Arc<dyn Clock>;

/// The host's CLOCK_MONOTONIC.
#[derive(Debug, Default, Clone, Copy)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_us(&self) -> u64 {
        monotonic_us()
    }

    fn sleep_until_us(&self, t_us: u64) {
        let now = monotonic_us();
        if t_us > now {
            std::thread::sleep(Duration::from_micros(t_us - now));
        }
    }
}

/// The host's clock, shared.
pub fn system_clock() -> SharedClock {
    Arc::new(MonotonicClock)
}

/// A clock that moves only when told (or when a thread sleeps on it, which jumps it to the
/// wake-up time at once): time-dependent behaviour becomes exact and instant in tests.
#[derive(Debug, Default)]
pub struct SimulatedClock {
    now_us: AtomicU64,
}

impl SimulatedClock {
    /// A clock reading `start_us`.
    pub fn new(start_us: u64) -> Self {
        SimulatedClock {
            now_us: AtomicU64::new(start_us),
        }
    }

    /// Moves the clock on by `us` microseconds.
    pub fn advance_us(&self, us: u64) {
        self.now_us.fetch_add(us, Ordering::AcqRel);
    }
}

impl Clock for SimulatedClock {
    fn now_us(&self) -> u64 {
        self.now_us.load(Ordering::Acquire)
    }

    fn sleep_until_us(&self, t_us: u64) {
        self.now_us.fetch_max(t_us, Ordering::AcqRel);
    }
}

/// Microseconds on CLOCK_MONOTONIC (0 if the clock cannot be read, which Linux never does).
pub fn monotonic_us() -> u64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000 + t.tv_nsec() as u64 / 1_000)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_simulated_clock_moves_only_forward_and_only_when_told() {
        let clock = SimulatedClock::new(1_000);
        assert_eq!(clock.now_us(), 1_000);
        clock.advance_us(500);
        assert_eq!(clock.now_us(), 1_500);
        clock.sleep_until_us(10_000);
        assert_eq!(clock.now_us(), 10_000, "sleeping jumps to the wake-up time");
        clock.sleep_until_us(2_000);
        assert_eq!(clock.now_us(), 10_000, "never backwards");
    }

    #[test]
    fn the_monotonic_clock_sleeps_until_the_time_asked() {
        let clock = MonotonicClock;
        let t = clock.now_us() + 2_000;
        clock.sleep_until_us(t);
        assert!(clock.now_us() >= t);
    }
}
