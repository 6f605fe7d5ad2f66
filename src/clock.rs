//! The monotonic clock in microseconds: the clock V4L2 stamps buffers with, so capture and
//! emit times in pose records are comparable with camera timestamps.

/// Microseconds on CLOCK_MONOTONIC (0 if the clock cannot be read, which Linux never does).
pub fn monotonic_us() -> u64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000 + t.tv_nsec() as u64 / 1_000)
        .unwrap_or(0)
}
