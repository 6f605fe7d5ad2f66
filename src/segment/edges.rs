//! Edges inside the silhouette: where the image's brightness or colour changes sharply between
//! two pixels of the subject (a forearm in front of the shirt, one leg in front of the other).
//! The silhouette's outline says nothing about a limb held in front of the body; these edges do.
//!
//! Per frame: the Sobel gradient of the luma and, for colour frames, the chroma (combined as
//! the colour gradient's strongest direction) over the mask's box, kept at pixels at least
//! [`INSET_PX`] inside the mask (the outline itself is the silhouette's job), above
//! [`EdgeDetector::threshold`] and a local maximum across the edge (non-maximum suppression
//! over the gradient's direction, quantised to 45°). Each edge pixel keeps its unit gradient
//! direction, whose sign (dark to bright) says nothing about the body, so users compare it up
//! to sign. Buffers are sized at start-up; nothing allocates per frame.

use crate::body::raster::Rect;
use rig_config::PixelFormat;

/// Least distance of an edge pixel from the silhouette's outline, pixels.
pub const INSET_PX: usize = 2;

/// Default least Sobel gradient magnitude of an edge, the rig file's default
/// (`segmentation.edge_threshold`): 3×3 Sobel, grey levels × 8, so a step of 10 grey levels
/// gives 40, and sensor noise of σ = 4 grey levels about 14 at one σ per channel. At 60 the
/// shading of the clothes' folds came through and the fit from the true pose on `sim-8cam`
/// got worse (run.bvh: 25.4 → 30.4 mm); at 100 it did not (24.6 mm).
pub const DEFAULT_THRESHOLD: f32 = 100.0;

/// Most edge pixels one `width` × `height` frame keeps: an eighth of its pixels (a thinned
/// edge inside a silhouette is far sparser).
pub fn max_edges(width: usize, height: usize) -> usize {
    width * height / 8
}

/// One edge pixel inside the silhouette.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EdgePixel {
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
    /// The unit gradient direction ×127 (x, y); its sign is arbitrary.
    pub normal: [i8; 2],
}

/// Finds the edges inside one camera's masks.
pub struct EdgeDetector {
    width: usize,
    height: usize,
    format: PixelFormat,
    /// Least Sobel gradient magnitude of an edge, grey levels × 8 (see [`DEFAULT_THRESHOLD`]);
    /// 0 or less: no edges.
    pub threshold: f32,
    /// Gradient magnitude over the last box (0 outside the inset mask).
    magnitude: Vec<f32>,
    /// The gradient (gx, gy) over the last box.
    gradient: Vec<[f32; 2]>,
}

impl EdgeDetector {
    /// Buffers for `width` × `height` frames in `format`.
    pub fn new(width: usize, height: usize, format: PixelFormat) -> Self {
        EdgeDetector {
            width,
            height,
            format,
            threshold: DEFAULT_THRESHOLD,
            magnitude: vec![0.0; width * height],
            gradient: vec![[0.0; 2]; width * height],
        }
    }

    /// Most edge pixels one frame can hold (a capacity for the caller's list).
    pub fn capacity(&self) -> usize {
        max_edges(self.width, self.height)
    }

    /// The brightness and colour at pixel (x, y): luma, and for YUYV the pixel pair's U and V
    /// (0 for grey frames).
    fn channels(&self, frame: &[u8], x: usize, y: usize) -> [f32; 3] {
        let i = y * self.width + x;
        match self.format {
            PixelFormat::Yuyv => {
                let pair = 4 * (i / 2);
                [
                    f32::from(frame[2 * i]),
                    f32::from(frame[pair + 1]),
                    f32::from(frame[pair + 3]),
                ]
            }
            PixelFormat::Grey => [f32::from(frame[i]), 0.0, 0.0],
        }
    }

    /// Writes the edge pixels of `frame` inside `mask` (255 = subject, one byte per pixel)
    /// within its box `bbox` into `out` (cleared first; at most its capacity, the rest
    /// dropped). A frame or mask of the wrong size gives none.
    pub fn detect(&mut self, frame: &[u8], mask: &[u8], bbox: Rect, out: &mut Vec<EdgePixel>) {
        out.clear();
        if self.threshold <= 0.0 {
            return;
        }
        let (w, h) = (self.width, self.height);
        let bytes = w * h * self.format.bytes_per_pixel();
        if frame.len() < bytes || mask.len() < w * h {
            return;
        }
        let m = INSET_PX;
        let (x0, y0) = (bbox.0.max(m + 1), bbox.1.max(m + 1));
        let (x1, y1) = (
            bbox.2.min(w.saturating_sub(m + 1)),
            bbox.3.min(h.saturating_sub(m + 1)),
        );
        if x1 <= x0 || y1 <= y0 {
            return;
        }
        let inside = |x: usize, y: usize| {
            let at = |dx: isize, dy: isize| {
                mask[(y as isize + dy) as usize * w + (x as isize + dx) as usize] != 0
            };
            let d = m as isize;
            at(0, 0)
                && at(-d, 0)
                && at(d, 0)
                && at(0, -d)
                && at(0, d)
                && at(-d, -d)
                && at(d, -d)
                && at(-d, d)
                && at(d, d)
        };
        // The gradient where the mask holds the pixel well inside; zero elsewhere in the box
        // (and on its rim, so the suppression's neighbours are always defined).
        for y in y0 - 1..=y1 {
            for x in x0 - 1..=x1 {
                let i = y * w + x;
                if y < y0 || y >= y1 || x < x0 || x >= x1 || !inside(x, y) {
                    self.magnitude[i] = 0.0;
                    continue;
                }
                let c = |dx: isize, dy: isize| {
                    self.channels(
                        frame,
                        (x as isize + dx) as usize,
                        (y as isize + dy) as usize,
                    )
                };
                let (nw, n, ne) = (c(-1, -1), c(0, -1), c(1, -1));
                let (wst, est) = (c(-1, 0), c(1, 0));
                let (sw, so, se) = (c(-1, 1), c(0, 1), c(1, 1));
                // The colour gradient's structure tensor (Di Zenzo): the direction and rate of
                // the strongest change over luma and chroma together.
                let (mut gxx, mut gyy, mut gxy) = (0.0, 0.0, 0.0);
                for k in 0..3 {
                    let gx = (ne[k] + 2.0 * est[k] + se[k]) - (nw[k] + 2.0 * wst[k] + sw[k]);
                    let gy = (sw[k] + 2.0 * so[k] + se[k]) - (nw[k] + 2.0 * n[k] + ne[k]);
                    gxx += gx * gx;
                    gyy += gy * gy;
                    gxy += gx * gy;
                }
                let half = 0.5 * (gxx - gyy);
                let lambda = 0.5 * (gxx + gyy) + (half * half + gxy * gxy).sqrt();
                let theta = 0.5 * (2.0 * gxy).atan2(gxx - gyy);
                let g = lambda.sqrt();
                self.gradient[i] = [g * theta.cos(), g * theta.sin()];
                self.magnitude[i] = g;
            }
        }
        let cap = out.capacity();
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * w + x;
                let g = self.magnitude[i];
                if g < self.threshold {
                    continue;
                }
                let [gx, gy] = self.gradient[i];
                // The neighbours across the edge: the gradient's direction to the nearest 45°.
                let (ax, ay) = (gx.abs(), gy.abs());
                let (dx, dy): (isize, isize) = if ax > 2.414 * ay {
                    (1, 0)
                } else if ay > 2.414 * ax {
                    (0, 1)
                } else if (gx > 0.0) == (gy > 0.0) {
                    (1, 1)
                } else {
                    (1, -1)
                };
                let before =
                    self.magnitude[(y as isize - dy) as usize * w + (x as isize - dx) as usize];
                let after =
                    self.magnitude[(y as isize + dy) as usize * w + (x as isize + dx) as usize];
                // Ties go to the first pixel in scan order, so a plateau keeps one line.
                if g < before || g <= after {
                    continue;
                }
                if out.len() >= cap {
                    return;
                }
                let q = |v: f32| (v / g * 127.0).round() as i8;
                out.push(EdgePixel {
                    x: x as u16,
                    y: y as u16,
                    normal: [q(gx), q(gy)],
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grey frame with a bright disc on a darker square, the whole square the mask.
    fn disc_on_square(w: usize, h: usize) -> (Vec<u8>, Vec<u8>) {
        let mut frame = vec![0u8; w * h];
        let mut mask = vec![0u8; w * h];
        for y in 10..50 {
            for x in 10..50 {
                mask[y * w + x] = 255;
                let (dx, dy) = (x as f64 - 30.0, y as f64 - 30.0);
                frame[y * w + x] = if dx * dx + dy * dy < 100.0 { 180 } else { 90 };
            }
        }
        (frame, mask)
    }

    /// Every edge pixel within `tolerance` pixels of the disc's rim (radius 10 about (30, 30)).
    fn assert_on_the_rim(edges: &[EdgePixel], tolerance: f64) {
        for e in edges {
            let (dx, dy) = (f64::from(e.x) - 30.0, f64::from(e.y) - 30.0);
            let r = (dx * dx + dy * dy).sqrt();
            assert!(
                (r - 10.0).abs() < tolerance,
                "edge at ({}, {}), r = {r}",
                e.x,
                e.y
            );
        }
    }

    #[test]
    fn a_disc_inside_the_mask_gives_a_thin_ring_of_edges_and_the_outline_none() {
        let (w, h) = (64, 64);
        let (frame, mask) = disc_on_square(w, h);
        let mut det = EdgeDetector::new(w, h, PixelFormat::Grey);
        let mut out = Vec::with_capacity(det.capacity());
        det.detect(&frame, &mask, (10, 10, 50, 50), &mut out);
        assert!(!out.is_empty());
        // On the disc's rim (radius 10), not on the mask's outline (the square's sides).
        assert_on_the_rim(&out, 2.0);
        for e in &out {
            let (dx, dy) = (f64::from(e.x) - 30.0, f64::from(e.y) - 30.0);
            let r = (dx * dx + dy * dy).sqrt();
            // The gradient points along the radius (up to sign).
            let n = (f64::from(e.normal[0]), f64::from(e.normal[1]));
            let cos = (n.0 * dx + n.1 * dy).abs() / (r * 127.0);
            assert!(
                cos > 0.8,
                "direction off the radius at ({}, {}): {cos}",
                e.x,
                e.y
            );
        }
        // About one pixel per pixel of the rim's 63-pixel circumference: a thin line.
        assert!(
            out.len() > 40 && out.len() < 110,
            "{} edge pixels",
            out.len()
        );
    }

    #[test]
    fn a_flat_subject_has_no_edges_and_wrong_sizes_give_none() {
        let (w, h) = (64, 64);
        let (mut frame, mask) = disc_on_square(w, h);
        frame.iter_mut().for_each(|p| *p = 100);
        let mut det = EdgeDetector::new(w, h, PixelFormat::Yuyv);
        let mut out = Vec::with_capacity(det.capacity());
        // A grey frame is too short for YUYV.
        det.detect(&frame, &mask, (10, 10, 50, 50), &mut out);
        assert!(out.is_empty());
        let yuyv: Vec<u8> = frame.iter().flat_map(|&y| [y, 128]).collect();
        det.detect(&yuyv, &mask, (10, 10, 50, 50), &mut out);
        assert!(out.is_empty());
        det.detect(&yuyv, &mask[..10], (10, 10, 50, 50), &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn a_colour_edge_of_equal_brightness_is_found_in_yuyv() {
        // A skin-coloured disc on a grey shirt of the same luma: only the chroma changes.
        let (w, h) = (64, 64);
        let (grey, mask) = disc_on_square(w, h);
        let yuyv: Vec<u8> = (0..w * h)
            .flat_map(|i| {
                let disc = grey[i] > 100;
                // Y, then U for even pixels and V for odd ones.
                let chroma = match (disc, i % 2) {
                    (true, 0) => 100,
                    (true, _) => 170,
                    (false, _) => 128,
                };
                [120, chroma]
            })
            .collect();
        let mut det = EdgeDetector::new(w, h, PixelFormat::Yuyv);
        let mut out = Vec::with_capacity(det.capacity());
        det.detect(&yuyv, &mask, (10, 10, 50, 50), &mut out);
        assert!(out.len() > 30, "{} edge pixels", out.len());
        assert_on_the_rim(&out, 2.5);
    }
}
