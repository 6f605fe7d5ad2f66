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
    /// The columns that have a site (the row pass's parabolas).
    site_columns: Vec<usize>,
    env_z: Vec<f32>,
    out_d: Vec<f32>,
    out_i: Vec<u32>,
    up_rows: Vec<f32>,
    near_row: Vec<u32>,
}

use multiversion::multiversion;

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
            site_columns: vec![0; m],
            env_z: vec![0.0; m + 1],
            out_d: vec![0.0; m],
            out_i: vec![0; m],
            up_rows: vec![0.0; n],
            near_row: vec![0; n],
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
        if w == 0 || h == 0 {
            return;
        }
        column_pass(
            sites,
            w,
            h,
            &mut self.up_rows[..w * h],
            &mut self.near_row[..w * h],
            &mut self.dist2[..w * h],
            &mut self.nearest[..w * h],
        );
        // Rows: combine the column results along x. A column's result is finite in every row
        // or in none (it has a site or not), so the envelope runs over the columns with sites
        // only, listed once.
        let mut columns = 0;
        for x in 0..w {
            if self.dist2[x] < INF {
                self.site_columns[columns] = x;
                columns += 1;
            }
        }
        for y in 0..h {
            let row = y * w;
            for k in 0..columns {
                let x = self.site_columns[k];
                self.col_f[k] = self.dist2[row + x];
                self.col_idx[k] = self.nearest[row + x];
            }
            self.envelope(columns, w);
            let (d, i) = (&self.out_d[..w], &self.out_i[..w]);
            for ((o, &d), (n, &i)) in self.dist2[row..row + w]
                .iter_mut()
                .zip(d)
                .zip(self.nearest[row..row + w].iter_mut().zip(i))
            {
                *o = if d >= INF * 0.5 { f32::INFINITY } else { d };
                *n = i;
            }
        }
    }

    /// The 1D transform over `n` positions of the `sites` parabolas `col_f[..sites]` (at
    /// positions `site_columns`, with site indices `col_idx`) into `out_d[..n]`, `out_i[..n]`.
    fn envelope(&mut self, sites: usize, n: usize) {
        let f = &self.col_f;
        let at = &self.site_columns;
        let v = &mut self.env_v;
        let z = &mut self.env_z;
        if sites == 0 {
            self.out_d[..n].fill(INF);
            self.out_i[..n].fill(u32::MAX);
            return;
        }
        // The lower envelope: v[0..=k] index the parabolas (into f), z[j]..z[j+1] the range
        // where parabola v[j] is lowest.
        let mut k = 0usize;
        v[0] = 0;
        z[0] = f32::NEG_INFINITY;
        z[1] = f32::INFINITY;
        for s_q in 1..sites {
            let q = at[s_q];
            loop {
                let s_p = v[k];
                let p = at[s_p];
                let s = ((f[s_q] + (q * q) as f32) - (f[s_p] + (p * p) as f32))
                    / (2.0 * (q as f32 - p as f32));
                if s <= z[k] && k > 0 {
                    k -= 1;
                    continue;
                }
                if s <= z[k] {
                    // k == 0: q's parabola is below everywhere considered; replace.
                    v[0] = s_q;
                    z[0] = f32::NEG_INFINITY;
                    z[1] = f32::INFINITY;
                    break;
                }
                k += 1;
                v[k] = s_q;
                z[k] = s;
                z[k + 1] = f32::INFINITY;
                break;
            }
        }
        // Position q belongs to the first parabola j with q <= z[j + 1]: each parabola fills
        // its whole range at once (a vectorisable loop; most rows have a few long ranges).
        let mut q0 = 0usize;
        for j in 0..=k {
            let end = if j == k {
                n
            } else {
                // Positions up to floor(z[j + 1]) (z is at most n here: q's are below n).
                let e = z[j + 1].floor();
                if e < 0.0 {
                    0
                } else {
                    (e as usize + 1).min(n)
                }
            };
            if end <= q0 {
                continue;
            }
            let (p, fp, idx) = (at[v[j]] as f32, f[v[j]], self.col_idx[v[j]]);
            for (q, (d, i)) in self.out_d[q0..end]
                .iter_mut()
                .zip(self.out_i[q0..end].iter_mut())
                .enumerate()
            {
                let dq = (q0 + q) as f32 - p;
                *d = dq * dq + fp;
                *i = idx;
            }
            q0 = end;
        }
    }
}

/// The column half of the transform: for every pixel the distance along y to the nearest
/// site in its column, squared, into `dist2`, and that site's index into `nearest` (`up` and
/// `near_row` are scratch; `w`, `h` > 0). Row-major sweeps, compiled for AVX2 and AVX-512 too
/// and chosen at run time.
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
fn column_pass(
    sites: &[u8],
    w: usize,
    h: usize,
    up: &mut [f32],
    near_row: &mut [u32],
    dist2: &mut [f32],
    nearest: &mut [u32],
) {
    // Columns: distance along y to the nearest site in the same column, by a downward and
    // an upward sweep over whole rows (row-major and vectorisable; the same 1D distances
    // as the column envelope). `up` holds the distance in rows as f32.
    for y in 0..h {
        let (done, rest) = up.split_at_mut(y * w);
        let (nd, nr) = near_row.split_at_mut(y * w);
        let cur = &mut rest[..w];
        let cur_n = &mut nr[..w];
        let srow = &sites[y * w..(y + 1) * w];
        if y == 0 {
            for ((c, n), &s) in cur.iter_mut().zip(cur_n.iter_mut()).zip(srow) {
                *c = if s != 0 { 0.0 } else { INF };
                *n = if s != 0 { 0 } else { u32::MAX };
            }
        } else {
            let prev = &done[(y - 1) * w..];
            let prev_n = &nd[(y - 1) * w..];
            for ((((c, n), &s), &p), &pn) in cur
                .iter_mut()
                .zip(cur_n.iter_mut())
                .zip(srow)
                .zip(prev)
                .zip(prev_n)
            {
                let site = s != 0;
                *c = if site { 0.0 } else { p + 1.0 };
                *n = if site { y as u32 } else { pn };
            }
        }
    }
    for y in (0..h.saturating_sub(1)).rev() {
        let (head, tail) = up.split_at_mut((y + 1) * w);
        let (nh, nt) = near_row.split_at_mut((y + 1) * w);
        let cur = &mut head[y * w..];
        let cur_n = &mut nh[y * w..];
        for (((c, n), &b), &bn) in cur
            .iter_mut()
            .zip(cur_n.iter_mut())
            .zip(&tail[..w])
            .zip(&nt[..w])
        {
            if b + 1.0 < *c {
                *c = b + 1.0;
                *n = bn;
            }
        }
    }
    for ((g, rows), (d2, near)) in up
        .chunks_exact(w)
        .zip(near_row.chunks_exact(w))
        .zip(dist2.chunks_exact_mut(w).zip(nearest.chunks_exact_mut(w)))
    {
        for (x, (((&g, &site_row), d2), near)) in g.iter().zip(rows).zip(d2).zip(near).enumerate() {
            let found = g < INF * 0.5;
            *d2 = if found { g * g } else { INF };
            *near = if found {
                site_row * w as u32 + x as u32
            } else {
                u32::MAX
            };
        }
    }
}

/// True when pixel (x, y) of the `width` × `height` `mask` is on the silhouette's boundary: a
/// foreground (non-zero) pixel with a background 4-neighbour, or on the image border. (x, y)
/// must lie inside the mask.
#[inline]
pub fn is_boundary_pixel(mask: &[u8], width: usize, height: usize, x: usize, y: usize) -> bool {
    let i = y * width + x;
    mask[i] != 0
        && (x == 0
            || y == 0
            || x + 1 == width
            || y + 1 == height
            || mask[i - 1] == 0
            || mask[i + 1] == 0
            || mask[i - width] == 0
            || mask[i + width] == 0)
}

/// Marks the boundary of `mask` (`width` wide) within the region `roi` = (x0, y0, w, h):
/// foreground pixels with a background 4-neighbour or on the image border. Writes `w * h`
/// flags (1 = boundary) into `out`, row-major within the region.
pub fn boundary_sites(
    mask: &[u8],
    width: usize,
    roi: (usize, usize, usize, usize),
    out: &mut [u8],
) {
    let height = mask.len() / width.max(1);
    let (rx0, ry0, rw, rh) = roi;
    for y in 0..rh {
        for x in 0..rw {
            let edge = is_boundary_pixel(mask, width, height, rx0 + x, ry0 + y);
            out[y * rw + x] = u8::from(edge);
        }
    }
}

/// The distance transform of a silhouette's boundary (foreground pixels with a background
/// 4-neighbour), computed over the silhouette's bounding box grown by a margin: ICP looks up
/// correspondences only near the silhouette, and beyond the margin it would reject them anyway.
pub struct BoundaryDistance {
    width: usize,
    height: usize,
    dt: DistanceTransform,
    sites: Vec<u8>,
    /// The region computed: x0, y0 (full-resolution pixels) and its width, height.
    pub roi: (usize, usize, usize, usize),
}

impl BoundaryDistance {
    /// Buffers for `width` × `height` masks.
    pub fn new(width: usize, height: usize) -> Self {
        BoundaryDistance {
            width,
            height,
            dt: DistanceTransform::new(width, height),
            sites: vec![0; width * height],
            roi: (0, 0, 0, 0),
        }
    }

    /// Computes the transform for `mask` (non-zero = silhouette) within its bounding box grown
    /// by `margin` pixels. An empty mask leaves an empty region.
    pub fn compute(&mut self, mask: &[u8], margin: usize) {
        let (w, h) = (self.width, self.height);
        self.roi = (0, 0, 0, 0);
        if mask.len() < w * h {
            return;
        }
        if let Some(bbox) = mask_bbox(mask, w, h) {
            self.compute_in_box(mask, bbox, margin);
        }
    }

    /// As [`compute`](Self::compute) when the caller already knows the mask's bounding box
    /// (x0, y0, x1, y1), exclusive ends: spares a pass over the image.
    pub fn compute_in_box(
        &mut self,
        mask: &[u8],
        bbox: (usize, usize, usize, usize),
        margin: usize,
    ) {
        let (w, h) = (self.width, self.height);
        self.roi = (0, 0, 0, 0);
        let (x0, y0, x1, y1) = bbox;
        if mask.len() < w * h || x1 <= x0 || y1 <= y0 || x1 > w || y1 > h {
            return;
        }
        let (rx0, ry0) = (x0.saturating_sub(margin), y0.saturating_sub(margin));
        let (rx1, ry1) = ((x1 + margin).min(w), (y1 + margin).min(h));
        let (rw, rh) = (rx1 - rx0, ry1 - ry0);
        boundary_sites(mask, w, (rx0, ry0, rw, rh), &mut self.sites);
        self.dt.compute_sized(&self.sites, rw, rh);
        self.roi = (rx0, ry0, rw, rh);
    }
}

impl BoundaryDistance {
    /// Squared distance (pixels²) from full-resolution pixel (x, y) to the nearest boundary
    /// pixel and that pixel's coordinates; `None` outside the computed region.
    pub fn lookup(&self, x: usize, y: usize) -> Option<(f32, (usize, usize))> {
        let (rx, ry, rw, rh) = self.roi;
        if x < rx || y < ry || x >= rx + rw || y >= ry + rh {
            return None;
        }
        let i = (y - ry) * rw + (x - rx);
        let n = self.dt.nearest[i];
        (n != u32::MAX).then(|| {
            (
                self.dt.dist2[i],
                (rx + n as usize % rw, ry + n as usize / rw),
            )
        })
    }
}

/// The bounding box (x0, y0, x1, y1) of the non-zero pixels of a `w` × `h` mask.
fn mask_bbox(mask: &[u8], w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let y0 = (0..h).find(|&y| mask[y * w..(y + 1) * w].iter().any(|&v| v != 0))?;
    let y1 = (y0..h)
        .rev()
        .find(|&y| mask[y * w..(y + 1) * w].iter().any(|&v| v != 0))
        .map_or(y0, |y| y)
        + 1;
    let (mut x0, mut x1) = (w, 0);
    for y in y0..y1 {
        let row = &mask[y * w..(y + 1) * w];
        if let (Some(a), Some(b)) = (
            row.iter().position(|&v| v != 0),
            row.iter().rposition(|&v| v != 0),
        ) {
            x0 = x0.min(a);
            x1 = x1.max(b + 1);
        }
    }
    Some((x0, y0, x1, y1))
}
