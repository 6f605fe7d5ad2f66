//! Deterministic randomness for the simulator: a counter-based hash (SplitMix64's finaliser),
//! so every random choice depends only on (seed, camera, frame, purpose) and not on the order
//! in which frames are rendered.

/// Purposes, mixed into the hash so different uses never share a stream.
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
pub enum Stream {
    /// Timestamp jitter.
    Jitter = 1,
    /// Random frame drops.
    Drop = 2,
    /// Which slice of the noise table a frame uses.
    Noise = 3,
    /// Garbage bytes of a corrupted frame.
    Garbage = 4,
    /// Subject perturbation signs.
    Perturb = 5,
    /// Scene texture.
    Texture = 6,
}

/// SplitMix64's output function: a bijective 64-bit mix.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A 64-bit hash of (seed, stream, a, b).
pub fn hash(seed: u64, stream: Stream, a: u64, b: u64) -> u64 {
    mix(mix(mix(seed ^ ((stream as u64) << 56)) ^ a) ^ b.rotate_left(17))
}

/// A uniform number in [0, 1) from a hash.
pub fn unit(h: u64) -> f64 {
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// A table of Gaussian noise (σ in grey levels, rounded to integers), filled once at start-up;
/// frames read it from a random offset, so per-frame noise costs an add per byte.
pub struct NoiseTable {
    values: Vec<i16>,
}

impl NoiseTable {
    /// 2^21 samples of N(0, σ²) from Box–Muller on the hash stream.
    pub fn new(seed: u64, sigma: f64) -> Self {
        let n = 1usize << 21;
        let mut values = Vec::with_capacity(n);
        let mut i = 0u64;
        while values.len() < n {
            let u1 = unit(hash(seed, Stream::Noise, i, 0)).max(1e-12);
            let u2 = unit(hash(seed, Stream::Noise, i, 1));
            let r = (-2.0 * u1.ln()).sqrt() * sigma;
            let a = std::f64::consts::TAU * u2;
            values.push((r * a.cos()).round().clamp(-255.0, 255.0) as i16);
            values.push((r * a.sin()).round().clamp(-255.0, 255.0) as i16);
            i += 1;
        }
        NoiseTable { values }
    }

    /// `len` consecutive noise samples starting at a position chosen by `start`; frames
    /// longer than the table reuse it (`len` is clamped to the table size).
    pub fn slice(&self, start: usize, len: usize) -> &[i16] {
        let len = len.min(self.values.len());
        let room = self.values.len() - len + 1;
        let s = start % room;
        &self.values[s..s + len]
    }

    /// Adds noise to every byte of `buf`, starting at a position chosen by `start`.
    pub fn add_to(&self, buf: &mut [u8], start: usize) {
        for chunk in buf.chunks_mut(self.values.len()) {
            let n = self.slice(start, chunk.len());
            for (b, &v) in chunk.iter_mut().zip(n) {
                *b = (*b as i16 + v).clamp(0, 255) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_has_the_requested_sigma() {
        let t = NoiseTable::new(7, 4.0);
        let n = t.values.len() as f64;
        let mean = t.values.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = t
            .values
            .iter()
            .map(|&v| (v as f64 - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!(mean.abs() < 0.02, "{mean}");
        // Rounding adds 1/12 to the variance.
        assert!(
            (var.sqrt() - (16.0f64 + 1.0 / 12.0).sqrt()).abs() < 0.03,
            "{}",
            var.sqrt()
        );
    }

    #[test]
    fn hash_is_deterministic_and_spread() {
        assert_eq!(hash(1, Stream::Drop, 2, 3), hash(1, Stream::Drop, 2, 3));
        assert_ne!(hash(1, Stream::Drop, 2, 3), hash(1, Stream::Jitter, 2, 3));
        let mean = (0..10_000)
            .map(|i| unit(hash(9, Stream::Drop, i, 0)))
            .sum::<f64>()
            / 10_000.0;
        assert!((mean - 0.5).abs() < 0.01);
    }
}
