//! The fast mask: threshold of log(p1/p2), a 3×3 morphological open and close, removal of
//! blobs below a minimum area. Buffers are allocated once.

/// Turns a log-likelihood-ratio image into a clean binary mask (255 = foreground).
pub struct MaskCleaner {
    width: usize,
    height: usize,
    tmp: Vec<u8>,
    labels: Vec<u32>,
    parent: Vec<u32>,
    area: Vec<u32>,
}

impl MaskCleaner {
    /// Buffers for `width` × `height` masks.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        MaskCleaner {
            width,
            height,
            tmp: vec![0; n],
            labels: vec![0; n],
            parent: Vec::with_capacity(n / 2 + 2),
            area: Vec::with_capacity(n / 2 + 2),
        }
    }

    /// Writes the mask of `llr > threshold`, cleaned, into `out`.
    pub fn run(&mut self, llr: &[f32], threshold: f32, min_area: u32, out: &mut [u8]) {
        for (o, &l) in out.iter_mut().zip(llr) {
            *o = if l > threshold { 255 } else { 0 };
        }
        // A 3x3 majority vote removes specks and fills pinholes in one pass; a close
        // (dilate, erode) then joins what the vote left ragged. (Pooling the evidence over 3x3
        // before thresholding was tried: it pushes the outline out by a pixel, F1 0.905.)
        self.majority(out);
        self.dilate(out);
        self.erode(out);
        self.remove_small_blobs(out, min_area);
    }

    /// Foreground where at least 5 of the 3x3 neighbourhood are (border replicated).
    fn majority(&mut self, m: &mut [u8]) {
        self.separable(
            m,
            |a, b, c| (a & 1) + (b & 1) + (c & 1),
            |a, b, c| if a + b + c >= 5 { 255 } else { 0 },
        );
    }

    fn erode(&mut self, m: &mut [u8]) {
        self.separable(m, |a, b, c| a & b & c, |a, b, c| a & b & c);
    }

    fn dilate(&mut self, m: &mut [u8]) {
        self.separable(m, |a, b, c| a | b | c, |a, b, c| a | b | c);
    }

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

    fn find(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            let p = parent[a as usize];
            parent[a as usize] = parent[p as usize];
            a = p;
        }
        a
    }

    /// Two-pass 8-connected labelling with union–find over the rows that hold foreground;
    /// blobs below `min_area` are cleared.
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
                            let (a, b) = (
                                Self::find(&mut self.parent, l),
                                Self::find(&mut self.parent, best),
                            );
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
                let r = Self::find(&mut self.parent, l);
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

/// `out[x] = f(row[x-1], row[x], row[x+1])` with the border replicated.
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

#[cfg(test)]
mod tests {
    use super::*;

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
