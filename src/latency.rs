//! A lock-free latency histogram: fixed buckets, written from one thread and read from any,
//! so measuring latency in the real-time loop allocates nothing.

use std::sync::atomic::{AtomicU64, Ordering};

/// Width of one bucket, microseconds.
pub const BUCKET_US: u64 = 10;
/// Buckets: 10 µs each up to 100 ms, and one for everything longer.
pub const BUCKETS: usize = 10_001;

/// Counts of latencies in 10 µs buckets.
pub struct LatencyHistogram {
    buckets: Box<[AtomicU64]>,
    count: AtomicU64,
    max_us: AtomicU64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for LatencyHistogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LatencyHistogram")
            .field("count", &self.count())
            .finish()
    }
}

impl LatencyHistogram {
    /// An empty histogram (allocated once, here).
    pub fn new() -> Self {
        LatencyHistogram {
            buckets: (0..BUCKETS).map(|_| AtomicU64::new(0)).collect(),
            count: AtomicU64::new(0),
            max_us: AtomicU64::new(0),
        }
    }

    /// Records one latency, microseconds.
    pub fn record(&self, us: u64) {
        let i = ((us / BUCKET_US) as usize).min(BUCKETS - 1);
        self.buckets[i].fetch_add(1, Ordering::Relaxed);
        self.count.fetch_add(1, Ordering::Relaxed);
        self.max_us.fetch_max(us, Ordering::Relaxed);
    }

    /// Latencies recorded.
    pub fn count(&self) -> u64 {
        self.count.load(Ordering::Relaxed)
    }

    /// The longest latency recorded, microseconds.
    pub fn max_us(&self) -> u64 {
        self.max_us.load(Ordering::Relaxed)
    }

    /// The `q`-quantile (0–1), milliseconds, at the upper edge of its bucket; 0 when empty.
    pub fn quantile_ms(&self, q: f64) -> f64 {
        let n = self.count();
        if n == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, b) in self.buckets.iter().enumerate() {
            seen += b.load(Ordering::Relaxed);
            if seen >= rank {
                if i == BUCKETS - 1 {
                    // The overflow bucket: the longest latency is the honest bound.
                    return self.max_us() as f64 / 1000.0;
                }
                let edge = (i as u64 + 1) * BUCKET_US;
                return edge.min(self.max_us().max(BUCKET_US)) as f64 / 1000.0;
            }
        }
        self.max_us() as f64 / 1000.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_follow_the_recorded_latencies() {
        let h = LatencyHistogram::new();
        assert_eq!(h.quantile_ms(0.5), 0.0);
        for us in 1..=1000 {
            h.record(us * 10);
        }
        assert!((h.quantile_ms(0.5) - 5.0).abs() <= 0.011);
        assert!((h.quantile_ms(0.99) - 9.9).abs() <= 0.011);
        assert_eq!(h.count(), 1000);
        h.record(10_000_000);
        assert_eq!(h.max_us(), 10_000_000);
        assert_eq!(
            h.quantile_ms(1.0),
            10_000.0,
            "beyond the buckets: the maximum"
        );
    }
}
