//! The nearest silhouette-boundary pixel within a fixed radius, for ICP's forward
//! correspondences: the boundary pixels bucketed into square cells (a counting sort, no
//! allocation per frame), a query scanning the cells within the radius. ICP only accepts
//! matches within its gate, so it needs the nearest boundary pixel only that close, and the
//! buckets cost a pass over the silhouette's box instead of a distance transform over the box
//! and its margin.

use super::distance::is_boundary_pixel;

/// Side of a bucket, pixels.
const CELL_PX: usize = 8;

/// Boundary pixels (foreground pixels with a background 4-neighbour, or on the image edge)
/// of one mask, bucketed for nearest-pixel queries within `radius`.
pub struct NearestBoundary {
    width: usize,
    height: usize,
    radius: usize,
    /// The bucket grid's first cell (cx, cy) and its size in cells, covering the mask's box.
    grid: (usize, usize, usize, usize),
    /// Per cell of the grid, its first point in `points` (and one past the last cell's end).
    starts: Vec<u32>,
    /// The boundary pixels (x, y), cell by cell.
    points: Vec<(u16, u16)>,
    /// The boundary pixels in scan order, before bucketing.
    scratch: Vec<(u16, u16)>,
}

impl NearestBoundary {
    /// Buffers for `width` × `height` masks (at most 65 536 on a side), answering queries
    /// within `radius` pixels.
    pub fn new(width: usize, height: usize, radius: usize) -> Self {
        let (w, h) = (width.min(1 << 16), height.min(1 << 16));
        let cells = w.div_ceil(CELL_PX) * h.div_ceil(CELL_PX);
        NearestBoundary {
            width: w,
            height: h,
            radius,
            grid: (0, 0, 0, 0),
            starts: vec![0; cells + 1],
            points: Vec::with_capacity(w * h),
            scratch: Vec::with_capacity(w * h),
        }
    }

    /// Buckets the boundary pixels of `mask` (non-zero = silhouette) inside its bounding box
    /// `bbox` = (x0, y0, x1, y1), exclusive ends. A mask of the wrong size or an empty box
    /// leaves no boundary.
    pub fn build(&mut self, mask: &[u8], bbox: (usize, usize, usize, usize)) {
        let (w, h) = (self.width, self.height);
        self.points.clear();
        self.scratch.clear();
        self.grid = (0, 0, 0, 0);
        let (x0, y0, x1, y1) = (bbox.0, bbox.1, bbox.2.min(w), bbox.3.min(h));
        if mask.len() < w * h || x1 <= x0 || y1 <= y0 {
            return;
        }
        for y in y0..y1 {
            for x in x0..x1 {
                if is_boundary_pixel(mask, w, h, x, y) {
                    self.scratch.push((x as u16, y as u16));
                }
            }
        }
        self.bucket((x0, y0, x1, y1));
    }

    /// Buckets `points` (pixels, inside the box `bbox` = (x0, y0, x1, y1), exclusive ends;
    /// others are skipped) instead of a mask's boundary: any set of pixels the nearest one of
    /// which is wanted, such as edge pixels. At most `width × height` are kept.
    pub fn build_from_points(
        &mut self,
        points: impl IntoIterator<Item = (u16, u16)>,
        bbox: (usize, usize, usize, usize),
    ) {
        let (w, h) = (self.width, self.height);
        self.points.clear();
        self.scratch.clear();
        self.grid = (0, 0, 0, 0);
        let (x0, y0, x1, y1) = (bbox.0, bbox.1, bbox.2.min(w), bbox.3.min(h));
        if x1 <= x0 || y1 <= y0 {
            return;
        }
        let cap = self.scratch.capacity();
        for (x, y) in points {
            let (xu, yu) = (x as usize, y as usize);
            if xu >= x0 && xu < x1 && yu >= y0 && yu < y1 && self.scratch.len() < cap {
                self.scratch.push((x, y));
            }
        }
        self.bucket((x0, y0, x1, y1));
    }

    /// Sorts `scratch`'s pixels (inside the box, clipped to the image) into the bucket grid.
    fn bucket(&mut self, (x0, y0, x1, y1): (usize, usize, usize, usize)) {
        let (cx0, cy0) = (x0 / CELL_PX, y0 / CELL_PX);
        let (gw, gh) = ((x1 - 1) / CELL_PX + 1 - cx0, (y1 - 1) / CELL_PX + 1 - cy0);
        self.grid = (cx0, cy0, gw, gh);
        let cell =
            |&(x, y): &(u16, u16)| (y as usize / CELL_PX - cy0) * gw + (x as usize / CELL_PX - cx0);
        // Counting sort: counts, then each cell's start, then the points in place.
        let starts = &mut self.starts[..=gw * gh];
        starts.fill(0);
        for p in &self.scratch {
            starts[cell(p) + 1] += 1;
        }
        for k in 1..starts.len() {
            starts[k] += starts[k - 1];
        }
        self.points.resize(self.scratch.len(), (0, 0));
        for p in &self.scratch {
            let c = cell(p);
            self.points[starts[c] as usize] = *p;
            starts[c] += 1;
        }
        // Each start was moved on to its cell's end: shift back.
        for k in (1..starts.len()).rev() {
            starts[k] = starts[k - 1];
        }
        starts[0] = 0;
    }

    /// The bucketed pixels (x, y), in bucket order.
    pub fn points(&self) -> &[(u16, u16)] {
        &self.points
    }

    /// Squared distance (pixels²) from pixel (x, y) to the nearest boundary pixel and that
    /// pixel's coordinates, when one lies within the radius. Cells are searched in rings of
    /// growing distance, and the search stops at the first ring that cannot hold anything
    /// nearer.
    pub fn lookup(&self, x: usize, y: usize) -> Option<(f32, (usize, usize))> {
        let (cx0, cy0, gw, gh) = self.grid;
        if gw == 0 || gh == 0 || x >= self.width || y >= self.height {
            return None;
        }
        let r = self.radius;
        let rings = r.div_ceil(CELL_PX) as isize;
        // The query's cell in grid coordinates (may lie outside the grid).
        let (qx, qy) = (
            (x / CELL_PX) as isize - cx0 as isize,
            (y / CELL_PX) as isize - cy0 as isize,
        );
        let (gw_i, gh_i) = (gw as isize, gh as isize);
        let mut best: Option<(usize, (u16, u16))> = None;
        let limit = r * r;
        let (ix, iy) = (x % CELL_PX, y % CELL_PX);
        let edge = (ix + 1).min(CELL_PX - ix).min(iy + 1).min(CELL_PX - iy);
        // Cells ax..=bx of grid row cy: contiguous in `points`.
        let scan = |cy: isize, ax: isize, bx: isize, best: &mut Option<(usize, (u16, u16))>| {
            if cy < 0 || cy >= gh_i {
                return;
            }
            let (ax, bx) = (ax.max(0), bx.min(gw_i - 1));
            if ax > bx {
                return;
            }
            let row = cy as usize * gw;
            let s = self.starts[row + ax as usize] as usize;
            let e = self.starts[row + bx as usize + 1] as usize;
            for &(px, py) in &self.points[s..e] {
                let (dx, dy) = ((px as usize).abs_diff(x), (py as usize).abs_diff(y));
                let d2 = dx * dx + dy * dy;
                if d2 <= limit && best.is_none_or(|(b, _)| d2 < b) {
                    *best = Some((d2, (px, py)));
                }
            }
        };
        for k in 0..=rings {
            if k >= 1 {
                // Anything in ring k lies beyond the square of rings 0..k−1 on one axis: at
                // least the query's distance to its own cell's nearest side plus k−1 cells.
                let near = (edge + (k - 1) as usize * CELL_PX).pow(2);
                if best.is_some_and(|(b, _)| b < near) || near > limit {
                    break;
                }
            }
            if k == 0 {
                scan(qy, qx, qx, &mut best);
                continue;
            }
            scan(qy - k, qx - k, qx + k, &mut best);
            scan(qy + k, qx - k, qx + k, &mut best);
            for cy in qy - k + 1..qy + k {
                scan(cy, qx - k, qx - k, &mut best);
                scan(cy, qx + k, qx + k, &mut best);
            }
        }
        best.map(|(d2, (px, py))| (d2 as f32, (px as usize, py as usize)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The nearest boundary pixel by brute force: (squared distance) within `radius`.
    fn brute(mask: &[u8], w: usize, h: usize, x: usize, y: usize, radius: usize) -> Option<usize> {
        let mut best = None;
        for py in 0..h {
            for px in 0..w {
                let edge = is_boundary_pixel(mask, w, h, px, py);
                let d2 = px.abs_diff(x).pow(2) + py.abs_diff(y).pow(2);
                if edge && d2 <= radius * radius && best.is_none_or(|b| d2 < b) {
                    best = Some(d2);
                }
            }
        }
        best
    }

    #[test]
    fn lookups_match_a_brute_force_search() {
        let (w, h, radius) = (97, 71, 26);
        let mut seed = 3u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize
        };
        let mut nb = NearestBoundary::new(w, h, radius);
        for _ in 0..6 {
            // A few random discs and boxes, some touching the image edge.
            let mut mask = vec![0u8; w * h];
            for _ in 0..3 {
                let (cx, cy, r) = (next() % w, next() % h, 3 + next() % 15);
                for y in 0..h {
                    for x in 0..w {
                        if x.abs_diff(cx).pow(2) + y.abs_diff(cy).pow(2) <= r * r {
                            mask[y * w + x] = 255;
                        }
                    }
                }
            }
            let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
            for y in 0..h {
                for x in 0..w {
                    if mask[y * w + x] != 0 {
                        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
                    }
                }
            }
            nb.build(&mask, (x0, y0, x1, y1));
            for y in 0..h {
                for x in 0..w {
                    let got = nb.lookup(x, y);
                    assert_eq!(
                        got.map(|(d2, _)| d2 as usize),
                        brute(&mask, w, h, x, y, radius),
                        "({x}, {y})"
                    );
                    if let Some((d2, (px, py))) = got {
                        assert_eq!(px.abs_diff(x).pow(2) + py.abs_diff(y).pow(2), d2 as usize);
                        assert_ne!(mask[py * w + px], 0);
                    }
                }
            }
        }
    }

    #[test]
    fn an_empty_or_wrong_sized_mask_has_no_boundary() {
        let mut nb = NearestBoundary::new(16, 16, 5);
        nb.build(&[0u8; 256], (0, 0, 0, 0));
        assert_eq!(nb.lookup(3, 3), None);
        nb.build(&[255u8; 10], (0, 0, 16, 16));
        assert_eq!(nb.lookup(3, 3), None);
        // A full mask: its boundary is the image edge.
        nb.build(&[255u8; 256], (0, 0, 16, 16));
        assert_eq!(nb.lookup(2, 8), Some((4.0, (0, 8))));
        assert_eq!(nb.lookup(8, 8), None);
    }
}
