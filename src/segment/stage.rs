//! Segmentation as a stage of its own: one [`Segmenter`] per camera (background model, fast
//! mask, optional level-set refinement) turns a frame into a [`SegmentedView`], a value that
//! holds the bit-packed mask inside its region of interest, the frame's sequence and timestamp,
//! and the mask's statistics. The tracker consumes such values and hands back what
//! segmentation needs next as a [`SegmentRequest`] (the window around the predicted subject,
//! the shape prior for the level set). Nothing here knows about tracking, so the stage can run
//! wherever the camera is.

use super::background::floor_shadow_region;
use super::edges::{max_edges, EdgeDetector, EdgePixel};
use super::mask::{pack_bytes, unpack_words};
use super::skin::{SkinDetector, SkinLocus};
use super::{BackgroundModel, LevelSet, MaskCleaner};
use crate::body::raster::{Rect, ShapeRaster, MAX_SHAPES};
use crate::body::PlacedShape;
use crate::capture::FrameFormat;
use crate::geometry::PinholeCamera;
use firmware_host::MAX_CAMERAS;
use glam::DVec2;
use rig_config::{Rig, SegmentationSettings};

/// How far the window grows when the silhouette reaches its edge, pixels.
const REGION_GROWTH_PX: usize = 40;

/// One camera's frame as the stage takes it.
#[derive(Debug, Clone, Copy)]
pub struct FrameIn<'a> {
    /// The frame's bytes in the camera's pixel format.
    pub pixels: &'a [u8],
    /// The driver's sequence number.
    pub sequence: u64,
    /// Capture time, microseconds.
    pub timestamp_us: u64,
}

/// What segmentation should do with the next frame set, from the tracker.
#[derive(Debug, Clone, Default)]
pub struct SegmentRequest {
    /// Per camera, the window to segment (x0, y0, x1, y1 in pixels, exclusive ends); `None`:
    /// the whole image (no prediction yet, or the track was lost).
    pub regions: [Option<Rect>; MAX_CAMERAS],
    /// The body model's shapes at the predicted pose, when the masks are to be refined by the
    /// level set towards them (empty: no refinement).
    pub shape_prior: heapless::Vec<PlacedShape, MAX_SHAPES>,
}

impl SegmentRequest {
    /// The shape prior, when there is one.
    pub fn shapes(&self) -> Option<&[PlacedShape]> {
        (!self.shape_prior.is_empty()).then_some(self.shape_prior.as_slice())
    }
}

/// Where a view's frame went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ViewState {
    /// No usable frame (missing, damaged or short).
    #[default]
    Missing,
    /// The frame went into learning the background; no mask yet.
    Learning,
    /// The frame was segmented: the view's mask is this frame's.
    Segmented,
}

/// Statistics of one mask.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MaskStats {
    /// Subject pixels.
    pub area: usize,
    /// Bounding box of the subject pixels (x0, y0, x1, y1), exclusive ends; all zero when
    /// there are none.
    pub bbox: Rect,
    /// Mean subject pixel (pixel centres at +0.5), pixels; zero when there are none.
    pub centroid: DVec2,
}

/// A mask, one bit per pixel, inside a region of interest (the subject's bounding box):
/// outside it every pixel is background. Its buffer is sized for the whole image once.
#[derive(Debug, Clone)]
pub struct PackedMask {
    roi: Rect,
    /// 64-bit words per row of the region.
    row_words: usize,
    words: Vec<u64>,
}

impl PackedMask {
    /// An empty mask with room for an image of `width` × `height` pixels.
    pub fn new(width: usize, height: usize) -> Self {
        PackedMask {
            roi: (0, 0, 0, 0),
            row_words: 0,
            words: Vec::with_capacity(width.div_ceil(64) * height),
        }
    }

    /// The region of interest (x0, y0, x1, y1), pixels; empty for an empty mask.
    pub fn roi(&self) -> Rect {
        self.roi
    }

    /// Bytes the mask's bits take (what a node would send for it).
    pub fn packed_bytes(&self) -> usize {
        self.words.len() * 8
    }

    /// Packs the non-zero pixels of `mask` (`width` pixels a row) inside `roi`.
    pub fn pack(&mut self, mask: &[u8], width: usize, roi: Rect) {
        let (x0, y0, x1, y1) = roi;
        self.words.clear();
        if x1 <= x0 || y1 <= y0 {
            self.roi = (0, 0, 0, 0);
            self.row_words = 0;
            return;
        }
        self.roi = roi;
        self.row_words = (x1 - x0).div_ceil(64);
        let (n, rw) = (x1 - x0, self.row_words);
        self.words.resize(rw * (y1 - y0), 0);
        let mut spill = [0u8; 64];
        for (y, words) in (y0..y1).zip(self.words.chunks_exact_mut(rw)) {
            let row = &mask[y * width + x0..y * width + x1];
            let whole = n / 64;
            pack_bytes(&row[..whole * 64], &mut words[..whole]);
            if n % 64 != 0 {
                spill.fill(0);
                spill[..n % 64].copy_from_slice(&row[whole * 64..]);
                pack_bytes(&spill, &mut words[whole..]);
            }
        }
    }

    /// Writes the mask into `mask` (`width` pixels a row; 255 = subject) inside its region;
    /// the caller has cleared what lies outside.
    pub fn unpack_into(&self, mask: &mut [u8], width: usize) {
        let (x0, y0, x1, y1) = self.roi;
        let n = x1 - x0;
        let mut spill = [0u8; 64];
        for (r, y) in (y0..y1).enumerate() {
            let bits = &self.words[r * self.row_words..(r + 1) * self.row_words];
            let row = &mut mask[y * width + x0..y * width + x1];
            let whole = n / 64;
            unpack_words(&bits[..whole], &mut row[..whole * 64]);
            if let (Some(&word), true) = (bits.get(whole), n % 64 != 0) {
                unpack_words(&[word], &mut spill);
                row[whole * 64..].copy_from_slice(&spill[..n % 64]);
            }
        }
    }
}

/// One camera's segmentation of one frame: a value the tracker (or another process) takes.
#[derive(Debug, Clone)]
pub struct SegmentedView {
    /// The camera's index in the rig.
    pub camera: usize,
    /// The frame's sequence number (0 when there was no frame).
    pub sequence: u64,
    /// The frame's capture time, microseconds (0 when there was no frame).
    pub timestamp_us: u64,
    /// What became of the frame.
    pub state: ViewState,
    /// The mask (subject pixels), bit-packed inside the subject's bounding box.
    pub mask: PackedMask,
    /// The window that was segmented (x0, y0, x1, y1), pixels; the mask is empty outside it.
    pub region: Rect,
    /// The mask's statistics.
    pub stats: MaskStats,
    /// True when the level set refined the mask.
    pub refined: bool,
    /// Colour edges inside the mask (see [`super::edges`]); capacity reserved once.
    pub edges: Vec<EdgePixel>,
    /// The outline of the skin inside the mask, with outward normals (see [`super::skin`]);
    /// capacity reserved once.
    pub skin: Vec<EdgePixel>,
}

/// The segmentation stage of one camera, its buffers sized at start-up.
pub struct Segmenter {
    camera: usize,
    raster: ShapeRaster,
    width: usize,
    height: usize,
    frame_bytes: usize,
    settings: SegmentationSettings,
    min_area: usize,
    background: BackgroundModel,
    cleaner: MaskCleaner,
    level_set: LevelSet,
    fast_mask: Vec<u8>,
    mask: Vec<u8>,
    model_mask: Vec<u8>,
    /// Finds the colour edges inside the mask.
    edges: EdgeDetector,
    /// Finds the skin inside the mask.
    skin: SkinDetector,
    /// This frame's window and the statistics of `mask`.
    region: Rect,
    stats: MaskStats,
    refined: bool,
}

impl SegmentedView {
    /// An empty result slot for a `width` × `height` camera, allocated once by its owner.
    pub fn new(camera: usize, width: usize, height: usize) -> Self {
        SegmentedView {
            camera,
            sequence: 0,
            timestamp_us: 0,
            state: ViewState::Missing,
            mask: PackedMask::new(width, height),
            region: (0, 0, width, height),
            stats: MaskStats::default(),
            refined: false,
            edges: Vec::with_capacity(max_edges(width, height)),
            skin: Vec::with_capacity(max_edges(width, height)),
        }
    }
}

impl Segmenter {
    /// The stage for camera `index` of `rig`.
    pub fn new(rig: &Rig, index: usize) -> Self {
        let c = &rig.cameras[index];
        let camera = PinholeCamera::from_rig(c);
        let format = FrameFormat {
            width: c.width,
            height: c.height,
            pixel_format: c.pixel_format,
        };
        let (w, h) = (c.width as usize, c.height as usize);
        let shadow_region = floor_shadow_region(&camera, &rig.volume, 1.0);
        Segmenter {
            camera: index,
            raster: ShapeRaster::new(&camera),
            width: w,
            height: h,
            frame_bytes: format.frame_bytes(),
            settings: rig.segmentation,
            min_area: rig.segmentation.min_blob_area as usize,
            background: BackgroundModel::new(format, rig.segmentation, shadow_region),
            cleaner: MaskCleaner::new(w, h),
            level_set: LevelSet::new(w, h, rig.segmentation.level_set_half_resolution),
            fast_mask: vec![0; w * h],
            mask: vec![0; w * h],
            model_mask: vec![0; w * h],
            edges: {
                let mut edges = EdgeDetector::new(w, h, c.pixel_format);
                edges.threshold = rig.segmentation.edge_threshold as f32;
                edges
            },
            skin: SkinDetector::new(
                w,
                h,
                c.pixel_format,
                rig.segmentation.skin.then_some(SkinLocus {
                    cb: rig.segmentation.skin_cb,
                    cr: rig.segmentation.skin_cr,
                }),
            ),
            region: (0, 0, w, h),
            stats: MaskStats::default(),
            refined: false,
        }
    }

    /// Image width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The background model (to load or save).
    pub fn background_mut(&mut self) -> &mut BackgroundModel {
        &mut self.background
    }

    /// True once the background is learned.
    pub fn is_ready(&self) -> bool {
        self.background.is_ready()
    }

    /// The last frame's mask, one byte per pixel (255 = subject), the whole image.
    pub fn mask(&self) -> &[u8] {
        &self.mask
    }

    /// The last frame's fast mask (before any refinement), one byte per pixel.
    pub fn fast_mask(&self) -> &[u8] {
        &self.fast_mask
    }

    /// The camera's index in the rig.
    pub fn camera(&self) -> usize {
        self.camera
    }

    /// A result slot sized for this camera.
    pub fn new_output(&self) -> SegmentedView {
        SegmentedView::new(self.camera, self.width, self.height)
    }

    /// Segments `frame` (`None`: none arrived) within `region` (`None`: the whole image), then
    /// refines the mask towards `shapes` when given. While the background is not learned the
    /// frame is learned from instead. A silhouette that reaches the window's edge may have
    /// been cut off (a limb faster than predicted): it is segmented once more with the window
    /// grown. The result goes into `out` (the caller's slot; nothing allocates).
    pub fn segment(
        &mut self,
        frame: Option<FrameIn<'_>>,
        region: Option<Rect>,
        shapes: Option<&[PlacedShape]>,
        out: &mut SegmentedView,
    ) {
        self.refined = false;
        let Some(frame) = frame else {
            out.edges.clear();
            out.skin.clear();
            self.finish(ViewState::Missing, 0, 0, out);
            return;
        };
        let pixels = frame.pixels;
        let mut state = self.fast(pixels, region);
        if state == ViewState::Segmented {
            let usable = self.stats.area >= self.min_area.max(1);
            if let Some(r) = region.filter(|r| usable && touches(self.stats.bbox, *r, self.width)) {
                let g = REGION_GROWTH_PX;
                let grown = (
                    r.0.saturating_sub(g),
                    r.1.saturating_sub(g),
                    (r.2 + g).min(self.width),
                    (r.3 + g).min(self.height),
                );
                state = self.fast(pixels, Some(grown));
            }
        }
        if let (ViewState::Segmented, Some(shapes)) = (state, shapes) {
            self.refine(pixels, shapes);
        }
        if state == ViewState::Segmented {
            self.edges
                .detect(pixels, &self.mask, self.stats.bbox, &mut out.edges);
            self.skin
                .detect(pixels, &self.mask, self.stats.bbox, &mut out.skin);
        } else {
            out.edges.clear();
            out.skin.clear();
        }
        self.finish(state, frame.sequence, frame.timestamp_us, out);
    }

    /// The fast mask of `frame` within `region`, and its statistics; learns the background
    /// instead while it is not ready.
    fn fast(&mut self, frame: &[u8], region: Option<Rect>) -> ViewState {
        // A short (truncated) buffer is no frame; callers drop those, this makes sure.
        if frame.len() < self.frame_bytes {
            return ViewState::Missing;
        }
        if !self.background.is_ready() {
            self.background.learn(frame);
            return ViewState::Learning;
        }
        let region = region.unwrap_or((0, 0, self.width, self.height));
        self.region = region;
        self.background.classify_region(frame, region);
        self.cleaner.run_region(
            &self.background.llr,
            self.settings.threshold as f32,
            self.settings.min_blob_area,
            region,
            &mut self.fast_mask,
        );
        // The whole image, not just the window: pixels the window left behind (the floor where
        // the subject's shadow was blended in) must keep recovering.
        self.background.update(frame, &self.fast_mask);
        self.mask.copy_from_slice(&self.fast_mask);
        // The clean-up may reach one row beyond the segmented region.
        let rows = (region.1.saturating_sub(1), (region.3 + 1).min(self.height));
        self.stats = mask_stats(&self.mask, self.width, rows);
        ViewState::Segmented
    }

    /// Replaces the mask by the level-set refinement pulled towards the model silhouette of
    /// `shapes`, with the subject's local colour in `frame` as its foreground density.
    fn refine(&mut self, frame: &[u8], shapes: &[PlacedShape]) {
        if shapes.len() > MAX_SHAPES {
            return;
        }
        self.raster.silhouette(shapes, &mut self.model_mask);
        self.region = (0, 0, self.width, self.height);
        self.level_set.refine_with_colour(
            frame,
            &self.background,
            &self.model_mask,
            &self.settings,
            &mut self.mask,
        );
        self.stats = mask_stats(&self.mask, self.width, (0, self.height));
        self.refined = true;
    }

    fn finish(&self, state: ViewState, sequence: u64, timestamp_us: u64, out: &mut SegmentedView) {
        out.camera = self.camera;
        out.state = state;
        out.sequence = sequence;
        out.timestamp_us = timestamp_us;
        out.refined = self.refined;
        out.region = self.region;
        if state == ViewState::Segmented {
            out.stats = self.stats;
            out.mask.pack(&self.mask, self.width, self.stats.bbox);
        } else {
            out.stats = MaskStats::default();
            out.mask.pack(&self.mask, self.width, (0, 0, 0, 0));
        }
    }
}

/// True when `bbox` reaches the left, top or right edge of `region` where that is not the
/// image's edge. The bottom edge is left out: below the feet is the floor, where the
/// subject's own shadow reaches the window's edge without anything being cut off.
fn touches(bbox: Rect, region: Rect, width: usize) -> bool {
    let (bx0, by0, bx1, _) = bbox;
    let (rx0, ry0, rx1, _) = region;
    (rx0 > 0 && bx0 <= rx0 + 1) || (ry0 > 0 && by0 <= ry0 + 1) || (rx1 < width && bx1 + 1 >= rx1)
}

/// Area, bounding box and centroid of the non-zero pixels of `mask` (`width` pixels a row) in
/// rows `rows.0 .. rows.1` (the rest of the mask must be empty).
pub fn mask_stats(mask: &[u8], width: usize, rows: (usize, usize)) -> MaskStats {
    let h = mask.len() / width.max(1);
    let (mut x0, mut y0, mut x1, mut y1) = (width, h, 0, 0);
    let (mut sx, mut sy, mut n) = (0u64, 0u64, 0usize);
    for y in rows.0..rows.1.min(h) {
        let row = &mask[y * width..(y + 1) * width];
        let Some(a) = first_set(row) else {
            continue;
        };
        let b = last_set(row).unwrap_or(a);
        x0 = x0.min(a);
        x1 = x1.max(b + 1);
        y0 = y0.min(y);
        y1 = y1.max(y + 1);
        for (x, &m) in row.iter().enumerate().take(b + 1).skip(a) {
            if m != 0 {
                sx += x as u64;
                sy += y as u64;
                n += 1;
            }
        }
    }
    if n == 0 {
        return MaskStats::default();
    }
    MaskStats {
        area: n,
        bbox: (x0, y0, x1, y1),
        centroid: DVec2::new(sx as f64 / n as f64 + 0.5, sy as f64 / n as f64 + 0.5),
    }
}

/// Bytes a row is scanned by at a time when looking for its first or last set byte: a
/// fixed-size chunk's OR compiles to vector instructions, a byte-by-byte search does not.
const SCAN_CHUNK: usize = 32;

/// Index of the first non-zero byte of `row`.
fn first_set(row: &[u8]) -> Option<usize> {
    let mut chunks = row.chunks_exact(SCAN_CHUNK);
    for (i, chunk) in (&mut chunks).enumerate() {
        if chunk.iter().fold(0, |acc, &m| acc | m) != 0 {
            return chunk
                .iter()
                .position(|&m| m != 0)
                .map(|p| i * SCAN_CHUNK + p);
        }
    }
    let base = row.len() - chunks.remainder().len();
    chunks
        .remainder()
        .iter()
        .position(|&m| m != 0)
        .map(|p| base + p)
}

/// Index of the last non-zero byte of `row`.
fn last_set(row: &[u8]) -> Option<usize> {
    let mut chunks = row.rchunks_exact(SCAN_CHUNK);
    for (i, chunk) in (&mut chunks).enumerate() {
        if chunk.iter().fold(0, |acc, &m| acc | m) != 0 {
            let start = row.len() - (i + 1) * SCAN_CHUNK;
            return chunk.iter().rposition(|&m| m != 0).map(|p| start + p);
        }
    }
    chunks.remainder().iter().rposition(|&m| m != 0)
}

/// Segments every camera of a frame set, `frames[c]` for `segmenters[c]`, with the views
/// halved recursively across the thread pool when `parallel` (rayon's join: no thread is
/// spawned and nothing allocates inside the pipeline's pool).
pub fn segment_all(
    segmenters: &mut [Segmenter],
    outputs: &mut [SegmentedView],
    frames: &[Option<FrameIn<'_>>],
    request: &SegmentRequest,
    parallel: bool,
) {
    if !parallel || segmenters.len() <= 1 {
        for (s, out) in segmenters.iter_mut().zip(outputs.iter_mut()) {
            let c = s.camera;
            let frame = frames.get(c).copied().flatten();
            let region = request.regions.get(c).copied().flatten();
            s.segment(frame, region, request.shapes(), out);
        }
        return;
    }
    let mid = segmenters.len() / 2;
    let (sa, sb) = segmenters.split_at_mut(mid);
    let (oa, ob) = outputs.split_at_mut(mid.min(outputs.len()));
    rayon::join(
        || segment_all(sa, oa, frames, request, parallel),
        || segment_all(sb, ob, frames, request, parallel),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The chunked scans agree with a byte-by-byte search on rows of any length, with the
        /// set bytes anywhere (in a chunk, across chunks, in the remainder).
        #[test]
        fn chunked_scans_find_the_first_and_last_set_byte(
            len in 0usize..200,
            set in prop::collection::vec(0usize..200, 0..4),
        ) {
            let mut row = vec![0u8; len];
            for &i in set.iter().filter(|&&i| i < len) {
                row[i] = 1 + (i % 250) as u8;
            }
            prop_assert_eq!(first_set(&row), row.iter().position(|&m| m != 0));
            prop_assert_eq!(last_set(&row), row.iter().rposition(|&m| m != 0));
        }

        /// Packing a mask into its bounding box and unpacking it gives the mask back, and the
        /// statistics match a plain count.
        #[test]
        fn a_packed_mask_unpacks_to_the_same_pixels(
            w in 1usize..150,
            h in 1usize..40,
            seed in any::<u64>(),
            density in 0.0f64..0.5,
        ) {
            let mut state = seed | 1;
            let mask: Vec<u8> = (0..w * h)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    if (state % 1000) as f64 / 1000.0 < density { 255 } else { 0 }
                })
                .collect();
            let stats = mask_stats(&mask, w, (0, h));
            prop_assert_eq!(stats.area, mask.iter().filter(|&&m| m != 0).count());
            let mut packed = PackedMask::new(w, h);
            packed.pack(&mask, w, stats.bbox);
            let mut back = vec![0u8; w * h];
            packed.unpack_into(&mut back, w);
            prop_assert_eq!(back, mask);
        }
    }
}
