//! Skin inside the silhouette: the subject's pixels whose chroma lies in the skin locus (BT.601
//! Cb and Cr ranges), and the outline of that region. Forearms, hands and the face are the
//! parts a silhouette loses first (thin, often in front of the body); their colour separates
//! them from clothing, and the outline says which part of the body an edge belongs to: a hand
//! hanging beside dark trousers is a skin region the model's hand must cover, not a bulge of the
//! thigh's outline.
//!
//! Per frame, over the mask's box: a pixel is skin when it is subject and its chroma is inside
//! the locus; a 3×3 majority vote (5 of 9) removes the speckle sensor noise makes of clothing
//! close to the locus. The region's boundary pixels are kept with the outward normal of the
//! region (away from skin, so its sign matters, as for the silhouette's outline). Grey frames
//! have no chroma and give none. Buffers are sized at start-up; nothing allocates per frame.

use super::edges::EdgePixel;
use crate::body::raster::Rect;
use rig_config::PixelFormat;

/// The skin locus in BT.601 chroma: a pixel is skin when Cb and Cr both lie in these ranges
/// (inclusive, 0–255). The default is the rig file's ([`rig_config::DEFAULT_SKIN_CB`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkinLocus {
    /// Cb (U) range.
    pub cb: [u8; 2],
    /// Cr (V) range.
    pub cr: [u8; 2],
}

impl Default for SkinLocus {
    fn default() -> Self {
        SkinLocus {
            cb: rig_config::DEFAULT_SKIN_CB,
            cr: rig_config::DEFAULT_SKIN_CR,
        }
    }
}

/// Finds the skin region inside one camera's masks and its outline.
pub struct SkinDetector {
    width: usize,
    height: usize,
    format: PixelFormat,
    locus: Option<SkinLocus>,
    /// Per pixel over the last box: 1 where the chroma is in the locus and the mask holds it.
    raw: Vec<u8>,
    /// Per pixel over the last box: 1 where the majority vote says skin.
    skin: Vec<u8>,
    /// The box the buffers were last written in.
    written: Rect,
}

impl SkinDetector {
    /// Buffers for `width` × `height` frames in `format`, finding `locus` (`None`: no skin).
    pub fn new(width: usize, height: usize, format: PixelFormat, locus: Option<SkinLocus>) -> Self {
        SkinDetector {
            width,
            height,
            format,
            locus,
            raw: vec![0; width * height],
            skin: vec![0; width * height],
            written: (0, 0, 0, 0),
        }
    }

    /// True where the last [`detect`](Self::detect) found skin (false outside its box).
    pub fn is_skin(&self, x: usize, y: usize) -> bool {
        x < self.width && y < self.height && self.skin[y * self.width + x] != 0
    }

    /// Writes the boundary pixels of the skin region of `frame` inside `mask` (255 = subject,
    /// one byte per pixel) within its box `bbox` into `out` (cleared first; at most its
    /// capacity, the rest dropped), each with the region's outward normal. A grey frame, no
    /// locus, or a frame or mask of the wrong size gives none.
    pub fn detect(&mut self, frame: &[u8], mask: &[u8], bbox: Rect, out: &mut Vec<EdgePixel>) {
        out.clear();
        let (w, h) = (self.width, self.height);
        let (x0, y0, x1, y1) = self.written;
        for y in y0..y1 {
            self.raw[y * w + x0..y * w + x1].fill(0);
            self.skin[y * w + x0..y * w + x1].fill(0);
        }
        self.written = (0, 0, 0, 0);
        let Some(locus) = self.locus else {
            return;
        };
        if self.format != PixelFormat::Yuyv
            || frame.len() < w * h * self.format.bytes_per_pixel()
            || mask.len() < w * h
        {
            return;
        }
        // One pixel in from the image's edge: the vote and the normals read the neighbours.
        let (x0, y0) = (bbox.0.max(1), bbox.1.max(1));
        let (x1, y1) = (
            bbox.2.min(w.saturating_sub(1)),
            bbox.3.min(h.saturating_sub(1)),
        );
        if x1 <= x0 || y1 <= y0 {
            return;
        }
        self.written = (x0 - 1, y0 - 1, x1 + 1, y1 + 1);
        let inside = |v: u8, [lo, hi]: [u8; 2]| v >= lo && v <= hi;
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * w + x;
                if mask[i] == 0 {
                    continue;
                }
                let pair = 4 * (i / 2);
                let (cb, cr) = (frame[pair + 1], frame[pair + 3]);
                self.raw[i] = u8::from(inside(cb, locus.cb) && inside(cr, locus.cr));
            }
        }
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * w + x;
                if mask[i] == 0 {
                    continue;
                }
                let votes: u8 = (0..3)
                    .map(|dy| {
                        let r = (y + dy - 1) * w + x;
                        self.raw[r - 1] + self.raw[r] + self.raw[r + 1]
                    })
                    .sum();
                self.skin[i] = u8::from(votes >= 5);
            }
        }
        let cap = out.capacity();
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * w + x;
                if self.skin[i] == 0 {
                    continue;
                }
                let edge = self.skin[i - 1] == 0
                    || self.skin[i + 1] == 0
                    || self.skin[i - w] == 0
                    || self.skin[i + w] == 0;
                if !edge {
                    continue;
                }
                let Some(normal) = self.outward(x, y) else {
                    continue;
                };
                if out.len() >= cap {
                    return;
                }
                out.push(EdgePixel {
                    x: x as u16,
                    y: y as u16,
                    normal,
                });
            }
        }
    }

    /// The region's outward unit normal at (x, y) ×127: away from the skin pixels of the 3×3
    /// neighbourhood (the vote has smoothed the region already). `None` where they balance.
    fn outward(&self, x: usize, y: usize) -> Option<[i8; 2]> {
        let (mut sx, mut sy) = (0i32, 0i32);
        for dy in -1i32..=1 {
            for dx in -1i32..=1 {
                let (px, py) = ((x as i32 + dx) as usize, (y as i32 + dy) as usize);
                if self.is_skin(px, py) {
                    sx += dx;
                    sy += dy;
                }
            }
        }
        let n = ((sx * sx + sy * sy) as f32).sqrt();
        (n > 0.0).then(|| {
            let q = |v: i32| (-(v as f32) / n * 127.0).round() as i8;
            [q(sx), q(sy)]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::pixels::rgb_to_yuv;

    /// A YUYV frame of `rgb` everywhere and `disc` inside the circle (cx, cy, r), with the
    /// whole image as the mask.
    fn frame_with_disc(
        w: usize,
        h: usize,
        rgb: [f32; 3],
        disc: [f32; 3],
        (cx, cy, r): (f32, f32, f32),
    ) -> (Vec<u8>, Vec<u8>) {
        let mut frame = vec![0u8; w * h * 2];
        for y in 0..h {
            for x in (0..w).step_by(2) {
                let inside = |x: usize| {
                    let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                    dx * dx + dy * dy <= r * r
                };
                let colour = |x: usize| {
                    let c = if inside(x) { disc } else { rgb };
                    rgb_to_yuv(c[0], c[1], c[2])
                };
                let (a, b) = (colour(x), colour(x + 1));
                let i = 2 * (y * w + x);
                frame[i] = a[0] as u8;
                frame[i + 1] = ((a[1] + b[1]) * 0.5) as u8;
                frame[i + 2] = b[0] as u8;
                frame[i + 3] = ((a[2] + b[2]) * 0.5) as u8;
            }
        }
        (frame, vec![255u8; w * h])
    }

    #[test]
    fn a_skin_disc_on_a_grey_shirt_has_its_outline_with_outward_normals() {
        let (w, h) = (64, 48);
        let (frame, mask) = frame_with_disc(
            w,
            h,
            [150.0, 152.0, 140.0],
            [196.0, 156.0, 128.0],
            (32.0, 24.0, 10.0),
        );
        let mut d = SkinDetector::new(w, h, PixelFormat::Yuyv, Some(SkinLocus::default()));
        let mut out = Vec::with_capacity(1000);
        d.detect(&frame, &mask, (0, 0, w, h), &mut out);
        assert!(d.is_skin(32, 24) && !d.is_skin(5, 5));
        // The outline of a disc of radius 10: about 2π·10 pixels, all near the circle.
        assert!(out.len() > 40 && out.len() < 90, "{}", out.len());
        for e in &out {
            let (dx, dy) = (e.x as f32 + 0.5 - 32.0, e.y as f32 + 0.5 - 24.0);
            let r = (dx * dx + dy * dy).sqrt();
            assert!((r - 10.0).abs() < 1.6, "({}, {}) at {r}", e.x, e.y);
            // Outward: along the radius.
            let cos = (dx * e.normal[0] as f32 + dy * e.normal[1] as f32) / (r * 127.0);
            assert!(cos > 0.7, "({}, {}) normal {:?}", e.x, e.y, e.normal);
        }
    }

    #[test]
    fn no_skin_on_clothing_outside_the_mask_in_grey_frames_or_without_a_locus() {
        let (w, h) = (64, 48);
        let skin = [196.0, 156.0, 128.0];
        let (frame, mut mask) = frame_with_disc(w, h, skin, skin, (0.0, 0.0, 0.0));
        let mut out = Vec::with_capacity(1000);
        // Clothing only: the shirt, trousers and the room's wall colour.
        for rgb in [
            [150.0, 152.0, 140.0],
            [92.0, 90.0, 98.0],
            [150.0, 150.0, 145.0],
        ] {
            let (f, m) = frame_with_disc(w, h, rgb, rgb, (0.0, 0.0, 0.0));
            let mut d = SkinDetector::new(w, h, PixelFormat::Yuyv, Some(SkinLocus::default()));
            d.detect(&f, &m, (0, 0, w, h), &mut out);
            assert!(out.is_empty() && !d.is_skin(32, 24), "{rgb:?}");
        }
        // Skin colour where the mask says background.
        mask.fill(0);
        let mut d = SkinDetector::new(w, h, PixelFormat::Yuyv, Some(SkinLocus::default()));
        d.detect(&frame, &mask, (0, 0, w, h), &mut out);
        assert!(out.is_empty() && !d.is_skin(32, 24));
        // No locus, or a grey frame.
        mask.fill(255);
        let mut d = SkinDetector::new(w, h, PixelFormat::Yuyv, None);
        d.detect(&frame, &mask, (0, 0, w, h), &mut out);
        assert!(out.is_empty());
        let grey = vec![128u8; w * h];
        let mut d = SkinDetector::new(w, h, PixelFormat::Grey, Some(SkinLocus::default()));
        d.detect(&grey, &mask, (0, 0, w, h), &mut out);
        assert!(out.is_empty());
    }
}
