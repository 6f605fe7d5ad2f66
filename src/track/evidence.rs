//! What one camera's frame tells the tracker: the segmentation (background model, fast mask,
//! optional level-set refinement), the silhouette's boundary pixels bucketed for the nearest
//! one within the ICP gate, image contour samples with outward normals, and the pixel rays.
//! Every buffer is allocated once per camera.

use crate::body::raster::{ShapeRaster, MAX_SHAPES};
use crate::body::PlacedShape;
use crate::capture::FrameFormat;
use crate::geometry::{PinholeCamera, PluckerLine};
use crate::segment::background::floor_shadow_region;
use crate::segment::{BackgroundModel, LevelSet, MaskCleaner, NearestBoundary};
use glam::{DMat3, DVec2, DVec3};
use rig_config::{Rig, SegmentationSettings};

/// Side of the grid cell in which one image contour sample is kept, pixels.
const SAMPLE_CELL_PX: usize = 5;

/// How far the nearest image boundary pixel is looked for, pixels: ICP rejects matches
/// farther than its gate (24 px) anyway.
pub const DISTANCE_MARGIN_PX: usize = 26;

/// One image silhouette contour sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagePoint {
    /// Pixel column.
    pub x: u16,
    /// Pixel row.
    pub y: u16,
    /// Outward unit normal of the silhouette at the pixel.
    pub normal: DVec2,
}

/// The per-camera evidence and its buffers.
pub struct ViewEvidence {
    /// The camera's calibration.
    pub camera: PinholeCamera,
    raster: ShapeRaster,
    camera_to_world: DMat3,
    width: usize,
    height: usize,
    frame_bytes: usize,
    settings: SegmentationSettings,
    background: BackgroundModel,
    cleaner: MaskCleaner,
    level_set: LevelSet,
    /// The silhouette the tracker uses for this frame (255 = subject).
    pub mask: Vec<u8>,
    fast_mask: Vec<u8>,
    model_mask: Vec<u8>,
    /// The silhouette's boundary pixels, for the nearest one within [`DISTANCE_MARGIN_PX`].
    pub boundary: NearestBoundary,
    samples: Vec<ImagePoint>,
    cell_taken: Vec<bool>,
    /// Outward normals of this frame's boundary pixels, ×127 (zero elsewhere or undefined).
    normals: Vec<[i8; 2]>,
    /// Subject pixels in `mask`.
    pub area: usize,
    /// Bounding box of `mask` (x0, y0, x1, y1), exclusive ends.
    pub bbox: (usize, usize, usize, usize),
    /// The region segmented this frame (x0, y0, x1, y1); the mask is empty outside it.
    pub region: (usize, usize, usize, usize),
    /// Mean pixel of `mask`.
    pub centroid: DVec2,
    /// True when this frame produced a mask (a frame arrived and the background is learned).
    pub segmented: bool,
    /// True when this frame's silhouette can be used (background learned, subject seen).
    pub usable: bool,
}

impl ViewEvidence {
    /// Buffers for camera `index` of `rig`.
    pub fn new(rig: &Rig, index: usize) -> Self {
        let c = &rig.cameras[index];
        let camera = PinholeCamera::from_rig(c);
        let format = FrameFormat {
            width: c.width,
            height: c.height,
            pixel_format: c.pixel_format,
        };
        let (w, h) = (c.width as usize, c.height as usize);
        let region = floor_shadow_region(&camera, &rig.volume, 1.0);
        ViewEvidence {
            raster: ShapeRaster::new(&camera),
            camera_to_world: camera.camera_to_world.matrix3,
            camera,
            width: w,
            height: h,
            frame_bytes: format.frame_bytes(),
            settings: rig.segmentation,
            background: BackgroundModel::new(format, rig.segmentation, region),
            cleaner: MaskCleaner::new(w, h),
            level_set: LevelSet::new(w, h, rig.segmentation.level_set_half_resolution),
            mask: vec![0; w * h],
            fast_mask: vec![0; w * h],
            model_mask: vec![0; w * h],
            boundary: NearestBoundary::new(w, h, DISTANCE_MARGIN_PX),
            samples: Vec::with_capacity(w * h / (SAMPLE_CELL_PX * SAMPLE_CELL_PX) + 1),
            cell_taken: vec![false; w.div_ceil(SAMPLE_CELL_PX) * h.div_ceil(SAMPLE_CELL_PX)],
            normals: vec![[0; 2]; w * h],
            area: 0,
            bbox: (0, 0, 0, 0),
            region: (0, 0, w, h),
            centroid: DVec2::ZERO,
            segmented: false,
            usable: false,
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

    /// The pixel-ray raster of this camera (for model silhouettes).
    pub fn raster(&self) -> &ShapeRaster {
        &self.raster
    }

    /// The background model (for saving and loading).
    pub fn background_mut(&mut self) -> &mut BackgroundModel {
        &mut self.background
    }

    /// Marks the view unusable for this frame (no frame, or a damaged one).
    pub fn clear(&mut self) {
        self.usable = false;
        self.segmented = false;
        self.samples.clear();
        self.area = 0;
    }

    /// Segments `frame` with the fast mask: learns the background while it is not ready,
    /// otherwise classifies, cleans and updates it. With `region` = (x0, y0, x1, y1) only that
    /// part of the image is classified (the tracker's window around the predicted subject) and
    /// the mask is empty elsewhere. Returns true when a mask was produced.
    pub fn segment(&mut self, frame: &[u8], region: Option<(usize, usize, usize, usize)>) -> bool {
        self.clear();
        // A short (truncated) buffer is no frame; callers drop those, this makes sure.
        if frame.len() < self.frame_bytes {
            return false;
        }
        if !self.background.is_ready() {
            self.background.learn(frame);
            return false;
        }
        let full = (0, 0, self.width, self.height);
        let region = region.unwrap_or(full);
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
        self.segmented = true;
        true
    }

    /// Uses `mask` (255 = subject, one byte per pixel) as this frame's silhouette instead of
    /// segmenting a frame: for tests and for masks made elsewhere.
    pub fn set_mask(&mut self, mask: &[u8]) {
        self.clear();
        if mask.len() == self.mask.len() {
            self.mask.copy_from_slice(mask);
            self.segmented = true;
        }
    }

    /// Replaces the fast mask by the level-set refinement pulled towards the model silhouette
    /// of `shapes` (the predicted pose), with the subject's local colour in `frame` (the frame
    /// just segmented) as its foreground density.
    pub fn refine(&mut self, frame: &[u8], shapes: &[PlacedShape]) {
        if !self.background.is_ready()
            || shapes.len() > MAX_SHAPES
            || frame.len() < self.frame_bytes
        {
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
    }

    /// Computes the silhouette statistics, the bucketed boundary pixels and the contour
    /// samples of `mask`; sets `usable` when at least `min_area` pixels are subject.
    pub fn prepare(&mut self, min_area: usize) {
        if !self.segmented {
            self.usable = false;
            return;
        }
        let (w, h) = (self.width, self.height);
        // Forget the last frame's boundary normals.
        let (px0, py0, px1, py1) = self.bbox;
        for y in py0..py1.min(h) {
            self.normals[y * w + px0..y * w + px1.min(w)].fill([0, 0]);
        }
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        let (mut sx, mut sy, mut n) = (0u64, 0u64, 0usize);
        // The clean-up may reach one row beyond the segmented region.
        let (ry0, ry1) = (self.region.1.saturating_sub(1), (self.region.3 + 1).min(h));
        for y in ry0..ry1 {
            let row = &self.mask[y * w..(y + 1) * w];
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
        self.area = n;
        self.samples.clear();
        if n < min_area.max(1) {
            self.usable = false;
            self.bbox = (0, 0, 0, 0);
            return;
        }
        self.bbox = (x0, y0, x1, y1);
        self.centroid = DVec2::new(sx as f64 / n as f64 + 0.5, sy as f64 / n as f64 + 0.5);
        self.boundary.build(&self.mask, self.bbox);
        // One boundary sample per grid cell.
        let cw = w.div_ceil(SAMPLE_CELL_PX);
        for y in y0..y1 {
            for x in x0..x1 {
                if !self.is_boundary(x, y) {
                    continue;
                }
                let normal = self.normal_from_mask(x, y);
                self.normals[y * w + x] = normal.map_or([0, 0], |n| {
                    [(n.x * 127.0).round() as i8, (n.y * 127.0).round() as i8]
                });
                let cell = (y / SAMPLE_CELL_PX) * cw + x / SAMPLE_CELL_PX;
                if let (false, Some(normal)) = (self.cell_taken[cell], normal) {
                    self.cell_taken[cell] = true;
                    self.samples.push(ImagePoint {
                        x: x as u16,
                        y: y as u16,
                        normal,
                    });
                }
            }
        }
        // Clear the box's cells for the next frame.
        for cy in y0 / SAMPLE_CELL_PX..y1.div_ceil(SAMPLE_CELL_PX) {
            for cx in x0 / SAMPLE_CELL_PX..x1.div_ceil(SAMPLE_CELL_PX) {
                self.cell_taken[cy * cw + cx] = false;
            }
        }
        self.usable = true;
    }

    fn inside(&self, x: isize, y: isize) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.mask[y as usize * self.width + x as usize] != 0
    }

    fn is_boundary(&self, x: usize, y: usize) -> bool {
        let (xi, yi) = (x as isize, y as isize);
        self.inside(xi, yi)
            && (!self.inside(xi - 1, yi)
                || !self.inside(xi + 1, yi)
                || !self.inside(xi, yi - 1)
                || !self.inside(xi, yi + 1))
    }

    /// The outward normal of the silhouette at boundary pixel (x, y) of this frame (as
    /// [`prepare`](Self::prepare) computed it); `None` off the boundary or where undefined.
    pub fn normal_at(&self, x: usize, y: usize) -> Option<DVec2> {
        let [a, b] = *self.normals.get(y * self.width + x)?;
        (a != 0 || b != 0).then(|| DVec2::new(a as f64, b as f64) / 127.0)
    }

    /// The outward normal from the mask: away from the subject pixels of the 5×5
    /// neighbourhood. `None` where they balance (a one-pixel-thin structure).
    fn normal_from_mask(&self, x: usize, y: usize) -> Option<DVec2> {
        let mut s = DVec2::ZERO;
        for dy in -2isize..=2 {
            for dx in -2isize..=2 {
                if self.inside(x as isize + dx, y as isize + dy) {
                    s += DVec2::new(dx as f64, dy as f64);
                }
            }
        }
        (-s).try_normalize()
    }

    /// The image contour samples of this frame.
    pub fn samples(&self) -> &[ImagePoint] {
        &self.samples
    }

    /// The ray through the centre of pixel (x, y) as a Plücker line.
    pub fn ray(&self, x: usize, y: usize) -> Option<PluckerLine> {
        let d = self.raster.dirs().get(y * self.width + x)?;
        let dir = self.camera_to_world * DVec3::new(d.x as f64, d.y as f64, d.z as f64);
        PluckerLine::from_point_direction(self.camera.centre(), dir)
    }

    /// Silhouette overlap of the model `shapes` with `mask`, sampling every `step`-th pixel of
    /// both boxes: intersection over union in [0, 1] (0 when either is empty).
    pub fn overlap(&self, shapes: &[PlacedShape], step: usize) -> f64 {
        let p = self.raster.prepare(shapes);
        let (mx0, my0, mx1, my1) = p.union;
        let (ox0, oy0, ox1, oy1) = self.bbox;
        if mx1 <= mx0 || ox1 <= ox0 {
            return 0.0;
        }
        let (x0, y0) = (mx0.min(ox0), my0.min(oy0));
        let (x1, y1) = (mx1.max(ox1), my1.max(oy1));
        let step = step.max(1);
        let (mut inter, mut union) = (0u32, 0u32);
        for y in (y0..y1).step_by(step) {
            for x in (x0..x1).step_by(step) {
                let i = y * self.width + x;
                let observed = self.mask[i] != 0;
                let in_box = x >= mx0 && x < mx1 && y >= my0 && y < my1;
                let model = in_box && self.raster.covers(&p, i);
                inter += u32::from(observed && model);
                union += u32::from(observed || model);
            }
        }
        if union == 0 {
            0.0
        } else {
            inter as f64 / union as f64
        }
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
    }
}
