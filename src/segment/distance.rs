//! The exact Euclidean distance transform (Felzenszwalb & Huttenlocher, 2012) with the index of
//! the nearest site for every pixel: one pass of the 1D lower envelope of parabolas per column,
//! then per row, linear in the pixel count. Buffers are allocated once.

/// Squared distances and nearest sites over an image.
pub struct DistanceTransform {
    capacity_width: usize,
    capacity_height: usize,
    width: usize,
    height: usize,
    /// Squared distance to the nearest site per pixel (f32::INFINITY when there is none).
    pub dist2: Vec<f32>,
    /// Index (y·width + x) of the nearest site per pixel (u32::MAX when there is none).
    pub nearest: Vec<u32>,
    col_f: Vec<f32>,
    col_idx: Vec<u32>,
    env_v: Vec<usize>,
    env_z: Vec<f32>,
    out_d: Vec<f32>,
    out_i: Vec<u32>,
}

const INF: f32 = 1e20;

impl DistanceTransform {
    /// Buffers for `width` × `height` images.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        let m = width.max(height);
        DistanceTransform {
            capacity_width: width,
            capacity_height: height,
            width,
            height,
            dist2: vec![INF; n],
            nearest: vec![u32::MAX; n],
            col_f: vec![0.0; m],
            col_idx: vec![0; m],
            env_v: vec![0; m],
            env_z: vec![0.0; m + 1],
            out_d: vec![0.0; m],
            out_i: vec![0; m],
        }
    }

    /// Computes the transform for the sites where `sites[i] != 0`.
    pub fn compute(&mut self, sites: &[u8]) {
        let (w, h) = (self.capacity_width, self.capacity_height);
        self.compute_sized(sites, w, h);
    }

    /// Computes the transform of a smaller `w` × `h` image (a region of interest) in the same
    /// buffers; `dist2` and `nearest` then hold `w * h` row-major entries. Does nothing when the
    /// image does not fit the buffers.
    pub fn compute_sized(&mut self, sites: &[u8], w: usize, h: usize) {
        if w * h > self.dist2.len() || w.max(h) > self.col_f.len() || sites.len() < w * h {
            return;
        }
        self.width = w;
        self.height = h;
        // Columns: distance along y to the nearest site in the same column.
        for x in 0..w {
            for y in 0..h {
                let i = y * w + x;
                let site = sites[i] != 0;
                self.col_f[y] = if site { 0.0 } else { INF };
                self.col_idx[y] = if site { i as u32 } else { u32::MAX };
            }
            self.envelope(h);
            for y in 0..h {
                self.dist2[y * w + x] = self.out_d[y];
                self.nearest[y * w + x] = self.out_i[y];
            }
        }
        // Rows: combine the column results along x.
        for y in 0..h {
            for x in 0..w {
                self.col_f[x] = self.dist2[y * w + x];
                self.col_idx[x] = self.nearest[y * w + x];
            }
            self.envelope(w);
            for x in 0..w {
                let d = self.out_d[x];
                self.dist2[y * w + x] = if d >= INF * 0.5 { f32::INFINITY } else { d };
                self.nearest[y * w + x] = self.out_i[x];
            }
        }
    }

    /// The 1D transform of `col_f[..n]` (with site indices `col_idx`) into `out_d`, `out_i`.
    fn envelope(&mut self, n: usize) {
        let f = &self.col_f;
        let v = &mut self.env_v;
        let z = &mut self.env_z;
        let mut k = 0usize;
        let mut started = false;
        for q in 0..n {
            if f[q] >= INF {
                continue;
            }
            if !started {
                v[0] = q;
                z[0] = f32::NEG_INFINITY;
                z[1] = f32::INFINITY;
                started = true;
                continue;
            }
            loop {
                let p = v[k];
                let s = ((f[q] + (q * q) as f32) - (f[p] + (p * p) as f32))
                    / (2.0 * (q as f32 - p as f32));
                if s <= z[k] && k > 0 {
                    k -= 1;
                    continue;
                }
                if s <= z[k] {
                    // k == 0: q's parabola is below everywhere considered; replace.
                    v[0] = q;
                    z[0] = f32::NEG_INFINITY;
                    z[1] = f32::INFINITY;
                    break;
                }
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = f32::INFINITY;
                break;
            }
        }
        if !started {
            for q in 0..n {
                self.out_d[q] = INF;
                self.out_i[q] = u32::MAX;
            }
            return;
        }
        let mut j = 0usize;
        for q in 0..n {
            while z[j + 1] < q as f32 {
                j += 1;
            }
            let p = v[j];
            let d = q as f32 - p as f32;
            self.out_d[q] = d * d + f[p];
            self.out_i[q] = self.col_idx[p];
        }
    }
}
