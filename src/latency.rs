//! A lock-free latency histogram: fixed buckets, written from one thread and read from any,
//! so measuring latency in the real-time loop allocates nothing.

use std::sync::atomic::{AtomicU64, Ordering};

/// Width of one fine bucket, microseconds (up to [`FINE_LIMIT_US`]).
pub const BUCKET_US: u64 = 10;
/// Fine buckets cover latencies below this, microseconds (100 ms).
pub const FINE_LIMIT_US: u64 = 100_000;
/// Width of one coarse bucket, microseconds (from 100 ms up to [`COARSE_LIMIT_US`]).
pub const COARSE_BUCKET_US: u64 = 1_000;
/// Coarse buckets cover latencies below this, microseconds (10 s); longer ones share the last
/// bucket.
pub const COARSE_LIMIT_US: u64 = 10_000_000;
const FINE: usize = (FINE_LIMIT_US / BUCKET_US) as usize;
const COARSE: usize = ((COARSE_LIMIT_US - FINE_LIMIT_US) / COARSE_BUCKET_US) as usize;
/// Buckets in all: 10 µs up to 100 ms, 1 ms up to 10 s, and one for everything longer.
pub const BUCKETS: usize = FINE + COARSE + 1;

fn bucket(us: u64) -> usize {
    if us < FINE_LIMIT_US {
        (us / BUCKET_US) as usize
    } else if us < COARSE_LIMIT_US {
        FINE + ((us - FINE_LIMIT_US) / COARSE_BUCKET_US) as usize
    } else {
        BUCKETS - 1
    }
}

/// The upper edge of bucket `i`, microseconds.
fn upper_edge(i: usize) -> u64 {
    if i < FINE {
        (i as u64 + 1) * BUCKET_US
    } else {
        FINE_LIMIT_US + (i - FINE) as u64 * COARSE_BUCKET_US + COARSE_BUCKET_US
    }
}

/// Counts of latencies: 10 µs buckets below 100 ms, 1 ms buckets below 10 s.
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
        let i = bucket(us);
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

    /// The `q`-quantile (0–1), milliseconds, at the upper edge of its bucket (within 10 µs
    /// below 100 ms, 1 ms below 10 s); 0 when empty.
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
                    // Beyond the buckets: the longest latency is the honest bound.
                    return self.max_us() as f64 / 1000.0;
                }
                return upper_edge(i).min(self.max_us().max(BUCKET_US)) as f64 / 1000.0;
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
