//! The fast mask: threshold of log(p1/p2), a 3×3 majority vote and a 3×3 close, removal of
//! blobs below a minimum area. The morphology runs on bit-packed rows (64 pixels per word, the
//! vote as a bit-sliced adder), the labelling on bytes. Buffers are allocated once.

use multiversion::multiversion;

/// Turns a log-likelihood-ratio image into a clean binary mask (255 = foreground).
pub struct MaskCleaner {
    width: usize,
    height: usize,
    /// 64-pixel words per packed row.
    words: usize,
    /// Bit planes: the mask, a scratch plane, and the two bits of the horizontal counts.
    plane: Vec<u64>,
    scratch: Vec<u64>,
    count0: Vec<u64>,
    count1: Vec<u64>,
    #[cfg(test)]
    tmp: Vec<u8>,
    #[cfg(test)]
    labels: Vec<u32>,
    /// Foreground runs of the last mask: (row, first x, end x exclusive, label).
    runs: Vec<(u32, u32, u32, u32)>,
    parent: Vec<u32>,
    area: Vec<u32>,
}

impl MaskCleaner {
    /// Buffers for `width` × `height` masks.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        let words = width.div_ceil(64);
        MaskCleaner {
            width,
            height,
            words,
            plane: vec![0; words * height],
            scratch: vec![0; words * height],
            count0: vec![0; words * height],
            count1: vec![0; words * height],
            #[cfg(test)]
            tmp: vec![0; n],
            #[cfg(test)]
            labels: vec![0; n],
            runs: Vec::with_capacity(n / 2 + height + 1),
            parent: Vec::with_capacity(n / 2 + height + 2),
            area: Vec::with_capacity(n / 2 + height + 2),
        }
    }

    /// Writes the mask of `llr > threshold`, cleaned, into `out`.
    pub fn run(&mut self, llr: &[f32], threshold: f32, min_area: u32, out: &mut [u8]) {
        let (w, h) = (self.width, self.height);
        self.run_region(llr, threshold, min_area, (0, 0, w, h), out);
    }

    /// As [`run`](Self::run), reading `llr` only inside `region` = (x0, y0, x1, y1) (exclusive
    /// ends): the mask is empty outside it.
    pub fn run_region(
        &mut self,
        llr: &[f32],
        threshold: f32,
        min_area: u32,
        region: (usize, usize, usize, usize),
        out: &mut [u8],
    ) {
        let (w, h) = (self.width, self.height);
        if llr.len() < w * h || out.len() < w * h || w == 0 || h == 0 {
            return;
        }
        let (x0, y0) = (region.0.min(w), region.1.min(h));
        let (x1, y1) = (region.2.min(w).max(x0), region.3.min(h).max(y0));
        self.pack(llr, threshold, (x0, y0, x1, y1));
        // A 3x3 majority vote removes specks and fills pinholes in one pass; a close
        // (dilate, erode) then joins what the vote left ragged. (Pooling the evidence over 3x3
        // before thresholding was tried: it pushes the outline out by a pixel, F1 0.905.)
        self.majority_bits();
        self.morph_bits(|a, b, c| a | b | c);
        self.morph_bits(|a, b, c| a & b & c);
        self.remove_small_runs(min_area);
        // The clean-up reaches one row past the region; nothing beyond.
        let (u0, u1) = (y0.saturating_sub(1), (y1 + 1).min(h));
        out[..u0 * w].fill(0);
        out[u1 * w..w * h].fill(0);
        self.unpack(out, u0, u1);
    }

    /// First pixel at or after `from` whose bit equals `set` in a packed row, or `width`.
    fn scan(row: &[u64], from: usize, width: usize, set: bool) -> usize {
        let mut x = from;
        while x < width {
            let (j, k) = (x / 64, x % 64);
            let word = if set { row[j] } else { !row[j] } >> k;
            if word != 0 {
                return (x + word.trailing_zeros() as usize).min(width);
            }
            x = (j + 1) * 64;
        }
        width
    }

    /// 8-connected components of the packed mask by runs (union–find over runs that touch in
    /// consecutive rows); components smaller than `min_area` are cleared.
    fn remove_small_runs(&mut self, min_area: u32) {
        if min_area == 0 {
            return;
        }
        let (w, words) = (self.width, self.words);
        self.runs.clear();
        self.parent.clear();
        self.area.clear();
        let mut prev = 0..0;
        for y in 0..self.height {
            let row = &self.plane[y * words..(y + 1) * words];
            let start = self.runs.len();
            let mut x = Self::scan(row, 0, w, true);
            while x < w {
                let end = Self::scan(row, x, w, false);
                let label = self.parent.len() as u32;
                self.parent.push(label);
                self.area.push(0);
                self.runs.push((y as u32, x as u32, end as u32, label));
                // 8-connected: previous-row runs overlapping [x - 1, end].
                for k in prev.clone() {
                    let (_, px0, px1, pl) = self.runs[k];
                    if (px0 as usize) <= end && (px1 as usize) + 1 > x {
                        let (a, b) = (find(&mut self.parent, label), find(&mut self.parent, pl));
                        if a != b {
                            let (lo, hi) = (a.min(b), a.max(b));
                            self.parent[hi as usize] = lo;
                        }
                    }
                }
                x = Self::scan(row, end, w, true);
            }
            prev = start..self.runs.len();
        }
        for k in 0..self.runs.len() {
            let (_, x0, x1, l) = self.runs[k];
            let root = find(&mut self.parent, l);
            self.area[root as usize] += x1 - x0;
        }
        for k in 0..self.runs.len() {
            let (y, x0, x1, l) = self.runs[k];
            let root = find(&mut self.parent, l);
            if self.area[root as usize] < min_area {
                let row = &mut self.plane[y as usize * words..(y as usize + 1) * words];
                for x in x0 as usize..x1 as usize {
                    row[x / 64] &= !(1u64 << (x % 64));
                }
            }
        }
    }

    /// Bits of the last word of a row that are real pixels.
    fn last_word_mask(&self) -> u64 {
        match self.width % 64 {
            0 => u64::MAX,
            r => (1u64 << r) - 1,
        }
    }

    /// Packs `llr > t` inside `region` into the bit plane; zero elsewhere.
    fn pack(&mut self, llr: &[f32], t: f32, region: (usize, usize, usize, usize)) {
        let (w, words) = (self.width, self.words);
        let (x0, y0, x1, y1) = region;
        self.plane.fill(0);
        for y in y0..y1 {
            let row = &llr[y * w..(y + 1) * w];
            let out = &mut self.plane[y * words..(y + 1) * words];
            // Whole words inside the region at once; the partial words at its ends bit by bit.
            let (full0, full1) = (x0.div_ceil(64), x1 / 64);
            if full1 > full0 {
                pack_words(&row[full0 * 64..full1 * 64], t, &mut out[full0..full1]);
            }
            for (j, word) in out
                .iter_mut()
                .enumerate()
                .take(x1.div_ceil(64))
                .skip(x0 / 64)
                .filter(|(j, _)| *j < full0 || *j >= full1)
            {
                let (a, b) = ((j * 64).max(x0), ((j + 1) * 64).min(x1));
                let mut bits = 0u64;
                for (k, &v) in row[a..b].iter().enumerate() {
                    bits |= u64::from(v > t) << (a - j * 64 + k);
                }
                *word = bits;
            }
        }
    }

    /// Writes rows `y0..y1` of the bit plane into `out` as bytes (255 = set).
    fn unpack(&self, out: &mut [u8], y0: usize, y1: usize) {
        let (w, words) = (self.width, self.words);
        for (row, bits) in out[y0 * w..y1 * w]
            .chunks_exact_mut(w)
            .zip(self.plane[y0 * words..y1 * words].chunks_exact(words))
        {
            let whole = w / 64;
            unpack_words(&bits[..whole], &mut row[..whole * 64]);
            if let (Some(&word), Some(tail)) = (bits.get(whole), row.get_mut(whole * 64..)) {
                for (k, o) in tail.iter_mut().enumerate() {
                    *o = if (word >> k) & 1 != 0 { 255 } else { 0 };
                }
            }
        }
    }

    /// The left and right neighbours of word `j` of `row`, border pixels replicated.
    fn neighbours(row: &[u64], j: usize, last_bit: u64) -> (u64, u64) {
        let c = row[j];
        let carry_left = if j == 0 { c & 1 } else { row[j - 1] >> 63 };
        let left = (c << 1) | carry_left;
        let right = if j + 1 < row.len() {
            (c >> 1) | (row[j + 1] << 63)
        } else {
            (c >> 1) | (c & last_bit)
        };
        (left, right)
    }

    /// Calls `f(index, left, centre, right)` for every word of `plane`, with each word's left and
    /// right neighbour bits (border replicated).
    fn horizontal_words(
        plane: &[u64],
        words: usize,
        width: usize,
        mut f: impl FnMut(usize, u64, u64, u64),
    ) {
        let last_bit = 1u64 << ((width - 1) % 64);
        for (y, row) in plane.chunks_exact(words).enumerate() {
            for j in 0..words {
                let (l, r) = Self::neighbours(row, j, last_bit);
                f(y * words + j, l, row[j], r);
            }
        }
    }

    /// `plane` := vertical `op` of the horizontal `op` of its 3x3 neighbourhood.
    fn morph_bits(&mut self, op: impl Fn(u64, u64, u64) -> u64) {
        let (h, words) = (self.height, self.words);
        let mask = self.last_word_mask();
        let scratch = &mut self.scratch;
        Self::horizontal_words(&self.plane, words, self.width, |i, l, c, r| {
            scratch[i] = op(l, c, r)
        });
        for y in 0..h {
            let (u, d) = (y.saturating_sub(1), (y + 1).min(h - 1));
            for j in 0..words {
                let v = op(
                    self.scratch[u * words + j],
                    self.scratch[y * words + j],
                    self.scratch[d * words + j],
                );
                self.plane[y * words + j] = if j + 1 == words { v & mask } else { v };
            }
        }
    }

    /// `plane` := 1 where at least 5 of the 3x3 neighbourhood are set: the horizontal counts
    /// (0..=3) as two bit planes, then their vertical sum (0..=9) by a bit-sliced adder.
    fn majority_bits(&mut self) {
        let (h, words) = (self.height, self.words);
        let mask = self.last_word_mask();
        let (count0, count1) = (&mut self.count0, &mut self.count1);
        Self::horizontal_words(&self.plane, words, self.width, |i, a, b, c| {
            count0[i] = a ^ b ^ c;
            count1[i] = (a & b) | (c & (a ^ b));
        });
        for y in 0..h {
            let (u, d) = (y.saturating_sub(1), (y + 1).min(h - 1));
            for j in 0..words {
                let (u0, u1) = (self.count0[u * words + j], self.count1[u * words + j]);
                let (c0, c1) = (self.count0[y * words + j], self.count1[y * words + j]);
                let (d0, d1) = (self.count0[d * words + j], self.count1[d * words + j]);
                // s = u + c (three bits), then t = s + d (four bits).
                let s0 = u0 ^ c0;
                let k0 = u0 & c0;
                let s1 = u1 ^ c1 ^ k0;
                let s2 = (u1 & c1) | (k0 & (u1 ^ c1));
                let t0 = s0 ^ d0;
                let m0 = s0 & d0;
                let t1 = s1 ^ d1 ^ m0;
                let m1 = (s1 & d1) | (m0 & (s1 ^ d1));
                let t2 = s2 ^ m1;
                let t3 = s2 & m1;
                let v = t3 | (t2 & (t1 | t0));
                self.plane[y * words + j] = if j + 1 == words { v & mask } else { v };
            }
        }
    }

    /// Byte reference of the vote (tests compare the bit-packed version with it).
    #[cfg(test)]
    fn majority(&mut self, m: &mut [u8]) {
        self.separable(
            m,
            |a, b, c| (a & 1) + (b & 1) + (c & 1),
            |a, b, c| if a + b + c >= 5 { 255 } else { 0 },
        );
    }

    #[cfg(test)]
    fn erode(&mut self, m: &mut [u8]) {
        self.separable(m, |a, b, c| a & b & c, |a, b, c| a & b & c);
    }

    #[cfg(test)]
    fn dilate(&mut self, m: &mut [u8]) {
        self.separable(m, |a, b, c| a | b | c, |a, b, c| a | b | c);
    }

    #[cfg(test)]
    /// A separable 3×3 filter: `across` over each row's neighbours into `tmp`, then `down` over
    /// each column's neighbours of `tmp` back into `m`; the border is replicated. Plain slice
    /// loops, so the compiler vectorises them.
    fn separable(
        &mut self,
        m: &mut [u8],
        across: impl Fn(u8, u8, u8) -> u8,
        down: impl Fn(u8, u8, u8) -> u8,
    ) {
        let (w, h) = (self.width, self.height);
        for y in 0..h {
            horizontal3(
                &m[y * w..(y + 1) * w],
                &mut self.tmp[y * w..(y + 1) * w],
                &across,
            );
        }
        for y in 0..h {
            let (up, here, dn) = (y.saturating_sub(1) * w, y * w, (y + 1).min(h - 1) * w);
            let (a, b, c) = (
                &self.tmp[up..up + w],
                &self.tmp[here..here + w],
                &self.tmp[dn..dn + w],
            );
            for (((o, &a), &b), &c) in m[here..here + w].iter_mut().zip(a).zip(b).zip(c) {
                *o = down(a, b, c);
            }
        }
    }

    /// Byte reference of the blob removal: two-pass 8-connected pixel labelling (tests compare
    /// the run-based version with it).
    #[cfg(test)]
    fn remove_small_blobs(&mut self, m: &mut [u8], min_area: u32) {
        if min_area == 0 {
            return;
        }
        let (w, h) = (self.width, self.height);
        let Some(y0) = (0..h).find(|&y| m[y * w..(y + 1) * w].iter().any(|&v| v != 0)) else {
            return;
        };
        let y1 = (y0..h)
            .rev()
            .find(|&y| m[y * w..(y + 1) * w].iter().any(|&v| v != 0))
            .map_or(y0, |y| y)
            + 1;
        self.parent.clear();
        self.parent.push(0);
        for y in y0..y1 {
            for x in 0..w {
                let i = y * w + x;
                if m[i] == 0 {
                    self.labels[i] = 0;
                    continue;
                }
                let mut best = 0u32;
                let above = y > y0;
                let neighbours = [
                    (x > 0).then(|| i - 1),
                    (above && x > 0).then(|| i - w - 1),
                    above.then(|| i - w),
                    (above && x + 1 < w).then(|| i - w + 1),
                ];
                for j in neighbours.into_iter().flatten() {
                    let l = self.labels[j];
                    if l != 0 {
                        if best == 0 {
                            best = l;
                        } else if l != best {
                            let (a, b) = (find(&mut self.parent, l), find(&mut self.parent, best));
                            if a != b {
                                let (lo, hi) = (a.min(b), a.max(b));
                                self.parent[hi as usize] = lo;
                            }
                        }
                    }
                }
                if best == 0 {
                    best = self.parent.len() as u32;
                    self.parent.push(best);
                }
                self.labels[i] = best;
            }
        }
        self.area.clear();
        self.area.resize(self.parent.len(), 0);
        let range = y0 * w..y1 * w;
        for i in range.clone() {
            let l = self.labels[i];
            if l != 0 {
                let r = find(&mut self.parent, l);
                self.labels[i] = r;
                self.area[r as usize] += 1;
            }
        }
        for (v, &l) in m[range.clone()].iter_mut().zip(&self.labels[range]) {
            if l != 0 && self.area[l as usize] < min_area {
                *v = 0;
            }
        }
    }
}

/// The root of `a` in a union–find forest, halving paths on the way.
fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let p = parent[a as usize];
        parent[a as usize] = parent[p as usize];
        a = p;
    }
    a
}

/// `out[x] = f(row[x-1], row[x], row[x+1])` with the border replicated.
#[cfg(test)]
fn horizontal3(row: &[u8], out: &mut [u8], f: &impl Fn(u8, u8, u8) -> u8) {
    let w = row.len();
    if w == 0 {
        return;
    }
    if w == 1 {
        out[0] = f(row[0], row[0], row[0]);
        return;
    }
    out[0] = f(row[0], row[0], row[1]);
    for (o, win) in out[1..w - 1].iter_mut().zip(row.windows(3)) {
        *o = f(win[0], win[1], win[2]);
    }
    out[w - 1] = f(row[w - 2], row[w - 1], row[w - 1]);
}

/// `out[j]` bit k = `values[64 j + k] > t`: fixed-size words the compiler turns into vector
/// compares and mask moves (compiled for AVX2 and AVX-512 too, chosen at run time).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
fn pack_words(values: &[f32], t: f32, out: &mut [u64]) {
    for (word, chunk) in out.iter_mut().zip(values.chunks_exact(64)) {
        let mut bits = 0u64;
        for (k, &v) in chunk.iter().enumerate() {
            bits |= u64::from(v > t) << k;
        }
        *word = bits;
    }
}

/// `out[j]` bit k = `bytes[64 j + k] != 0` (multiversioned as [`pack_words`]).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
pub(crate) fn pack_bytes(bytes: &[u8], out: &mut [u64]) {
    for (word, chunk) in out.iter_mut().zip(bytes.chunks_exact(64)) {
        let mut bits = 0u64;
        for (k, &v) in chunk.iter().enumerate() {
            bits |= u64::from(v != 0) << k;
        }
        *word = bits;
    }
}

/// `out[64 j + k]` = 255 where bit k of `words[j]` is set, else 0 (multiversioned as
/// [`pack_words`]).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
pub(crate) fn unpack_words(words: &[u64], out: &mut [u8]) {
    for (&word, chunk) in words.iter().zip(out.chunks_exact_mut(64)) {
        for (k, o) in chunk.iter_mut().enumerate() {
            *o = 0u8.wrapping_sub(((word >> k) & 1) as u8);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn bit_packed_morphology_equals_the_byte_reference(w in 1usize..150, h in 1usize..40, seed in any::<u64>(), density in 0.0f64..1.0) {
            let mut state = seed | 1;
            let llr: Vec<f32> = (0..w * h).map(|_| {
                state ^= state << 13; state ^= state >> 7; state ^= state << 17;
                if ((state % 1000) as f64) < density * 1000.0 { 1.0 } else { -1.0 }
            }).collect();
            for min_area in [0u32, 1, 7, 40] {
                let mut fast = vec![0u8; w * h];
                let mut c = MaskCleaner::new(w, h);
                c.run(&llr, 0.0, min_area, &mut fast);
                let mut slow: Vec<u8> = llr.iter().map(|&l| if l > 0.0 { 255 } else { 0 }).collect();
                c.majority(&mut slow);
                c.dilate(&mut slow);
                c.erode(&mut slow);
                c.remove_small_blobs(&mut slow, min_area);
                prop_assert_eq!(fast, slow, "min_area {}", min_area);
            }
        }
    }

    #[test]
    fn specks_go_blobs_stay_holes_fill() {
        let (w, h) = (40, 30);
        let mut llr = vec![-5.0f32; w * h];
        // A 12x12 blob with a one-pixel hole, and a lone speck.
        for y in 5..17 {
            for x in 5..17 {
                llr[y * w + x] = 5.0;
            }
        }
        llr[10 * w + 10] = -5.0;
        llr[25 * w + 30] = 5.0;
        let mut out = vec![0u8; w * h];
        MaskCleaner::new(w, h).run(&llr, 0.0, 20, &mut out);
        assert_eq!(out[10 * w + 10], 255, "hole filled");
        assert_eq!(out[25 * w + 30], 0, "speck removed");
        assert_eq!(out[6 * w + 6], 255);
        // The vote rounds the four square corners (each sees 4 of 9 foreground).
        assert_eq!(out.iter().filter(|&&m| m != 0).count(), 140);
    }
}
