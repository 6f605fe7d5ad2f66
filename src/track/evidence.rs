//! What one camera's frame tells the tracker: the silhouette (a [`SegmentedView`] from the
//! segmentation stage, unpacked), its boundary pixels bucketed for the nearest one within the
//! ICP gate, image contour samples with outward normals, and the pixel rays. Every buffer is
//! allocated once per camera.

use crate::body::raster::{Prepared, Rect, ShapeRaster};
use crate::body::PlacedShape;
use crate::geometry::{PinholeCamera, PluckerLine};
use crate::segment::edges::EdgePixel;
use crate::segment::stage::{mask_stats, MaskStats, SegmentedView, ViewState};
use crate::segment::NearestBoundary;
use glam::{DMat3, DVec2, DVec3};
use rig_config::Rig;

/// Side of the grid cell in which one image contour sample is kept, pixels.
const SAMPLE_CELL_PX: usize = 5;

/// How far the nearest image boundary pixel is looked for, pixels: ICP rejects matches
/// farther than its gate (24 px) anyway.
pub const DISTANCE_MARGIN_PX: usize = 26;

/// How far the nearest edge inside the silhouette is looked for, pixels: a limb in front of
/// the body is matched to a nearby edge only (the interior holds other edges: the shirt's
/// hem, folds, the other limb).
pub const EDGE_MARGIN_PX: usize = 10;

/// How far the nearest skin outline pixel is looked for, pixels: as far as ICP's gate (24 px).
pub const SKIN_MARGIN_PX: usize = 24;

/// How far inside the skin region its outline samples are probed for the model's skin parts,
/// pixels.
const SKIN_PROBE_PX: f64 = 1.5;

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

/// How many of `views` can be used this frame set ([`ViewEvidence::usable`]).
pub fn usable_views(views: &[ViewEvidence]) -> usize {
    views.iter().filter(|v| v.usable).count()
}

/// The per-camera evidence and its buffers.
pub struct ViewEvidence {
    /// The camera's calibration.
    pub camera: PinholeCamera,
    raster: ShapeRaster,
    camera_to_world: DMat3,
    width: usize,
    height: usize,
    /// The silhouette the tracker uses for this frame (255 = subject).
    pub mask: Vec<u8>,
    /// The part of `mask` that may hold subject pixels (cleared before the next one).
    written: Rect,
    /// The silhouette's boundary pixels, for the nearest one within [`DISTANCE_MARGIN_PX`].
    pub boundary: NearestBoundary,
    /// The colour edges inside the silhouette, for the nearest one within
    /// [`EDGE_MARGIN_PX`] (their directions in `normals`, up to sign).
    pub edges: NearestBoundary,
    /// The outline of the skin inside the silhouette, for the nearest pixel within
    /// [`SKIN_MARGIN_PX`] (its outward normals in `skin_normals`).
    pub skin: NearestBoundary,
    skin_normals: Vec<[i8; 2]>,
    skin_samples: Vec<ImagePoint>,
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
        let (w, h) = (c.width as usize, c.height as usize);
        ViewEvidence {
            raster: ShapeRaster::new(&camera),
            camera_to_world: camera.camera_to_world.matrix3,
            camera,
            width: w,
            height: h,
            mask: vec![0; w * h],
            written: (0, 0, 0, 0),
            boundary: NearestBoundary::new(w, h, DISTANCE_MARGIN_PX),
            edges: NearestBoundary::new(w, h, EDGE_MARGIN_PX),
            skin: NearestBoundary::new(w, h, SKIN_MARGIN_PX),
            skin_normals: vec![[0; 2]; w * h],
            skin_samples: Vec::with_capacity(w * h / (SAMPLE_CELL_PX * SAMPLE_CELL_PX) + 1),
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

    /// Marks the view unusable for this frame (no frame, or a damaged one).
    pub fn clear(&mut self) {
        self.usable = false;
        self.segmented = false;
        self.samples.clear();
        self.area = 0;
        self.edges.build_from_points([], (0, 0, 0, 0));
        self.clear_skin();
    }

    /// Forgets the last frame's skin outline.
    fn clear_skin(&mut self) {
        // The samples are outline pixels, all among the points.
        for &(x, y) in self.skin.points() {
            self.skin_normals[y as usize * self.width + x as usize] = [0, 0];
        }
        self.skin_samples.clear();
        self.skin.build_from_points([], (0, 0, 0, 0));
    }

    /// Takes `view` (the segmentation stage's result for this camera) as this frame's
    /// silhouette and prepares it; usable when at least `min_area` pixels are subject.
    pub fn accept(&mut self, view: &SegmentedView, min_area: usize) {
        self.clear();
        if view.state != ViewState::Segmented {
            self.prepare_with(None, min_area);
            return;
        }
        self.clear_written();
        view.mask.unpack_into(&mut self.mask, self.width);
        self.written = view.mask.roi();
        self.region = view.region;
        self.segmented = true;
        self.prepare_with(Some(view.stats), min_area);
        self.accept_edges(&view.edges);
        self.accept_skin(&view.skin);
    }

    /// Takes this frame's skin outline: its pixels for the nearest one, their normals, and
    /// one sample per grid cell for the reverse correspondences. Called after
    /// [`clear`](Self::clear) (by [`accept`](Self::accept)).
    fn accept_skin(&mut self, outline: &[EdgePixel]) {
        if !self.usable {
            return;
        }
        let (x0, y0, x1, y1) = self.bbox;
        let cw = self.width.div_ceil(SAMPLE_CELL_PX);
        for e in outline {
            let (x, y) = (e.x as usize, e.y as usize);
            if x < x0 || x >= x1 || y < y0 || y >= y1 {
                continue;
            }
            self.skin_normals[y * self.width + x] = e.normal;
            let cell = (y / SAMPLE_CELL_PX) * cw + x / SAMPLE_CELL_PX;
            let normal = DVec2::new(e.normal[0] as f64, e.normal[1] as f64) / 127.0;
            if !self.cell_taken[cell] {
                if let Some(normal) = normal.try_normalize() {
                    self.cell_taken[cell] = true;
                    self.skin_samples.push(ImagePoint {
                        x: e.x,
                        y: e.y,
                        normal,
                    });
                }
            }
        }
        for s in &self.skin_samples {
            let cell = (s.y as usize / SAMPLE_CELL_PX) * cw + s.x as usize / SAMPLE_CELL_PX;
            self.cell_taken[cell] = false;
        }
        self.skin
            .build_from_points(outline.iter().map(|e| (e.x, e.y)), self.bbox);
    }

    /// The skin region's outward normal at outline pixel (x, y) of this frame; `None`
    /// elsewhere.
    pub fn skin_normal_at(&self, x: usize, y: usize) -> Option<DVec2> {
        let [a, b] = *self.skin_normals.get(y * self.width + x)?;
        (a != 0 || b != 0).then(|| DVec2::new(a as f64, b as f64) / 127.0)
    }

    /// One skin outline sample per grid cell, with the region's outward normal.
    pub fn skin_samples(&self) -> &[ImagePoint] {
        &self.skin_samples
    }

    /// Takes this frame's edges inside the silhouette (after `prepare_with`: their
    /// directions go where the boundary's normals are, which the next frame clears).
    fn accept_edges(&mut self, edges: &[EdgePixel]) {
        if !self.usable {
            self.edges.build_from_points([], (0, 0, 0, 0));
            return;
        }
        let (x0, y0, x1, y1) = self.bbox;
        for e in edges {
            let (x, y) = (e.x as usize, e.y as usize);
            if x >= x0 && x < x1 && y >= y0 && y < y1 {
                self.normals[y * self.width + x] = e.normal;
            }
        }
        self.edges
            .build_from_points(edges.iter().map(|e| (e.x, e.y)), self.bbox);
    }

    /// Zeroes the part of the mask the last silhouette was written to.
    fn clear_written(&mut self) {
        let (x0, y0, x1, y1) = self.written;
        for y in y0..y1.min(self.height) {
            self.mask[y * self.width + x0..y * self.width + x1.min(self.width)].fill(0);
        }
        self.written = (0, 0, 0, 0);
    }

    /// Uses `mask` (255 = subject, one byte per pixel) as this frame's silhouette instead of
    /// segmenting a frame: for tests and for masks made elsewhere. Call
    /// [`prepare`](Self::prepare) next.
    pub fn set_mask(&mut self, mask: &[u8]) {
        self.clear();
        if mask.len() == self.mask.len() {
            self.mask.copy_from_slice(mask);
            self.written = (0, 0, self.width, self.height);
            self.region = (0, 0, self.width, self.height);
            self.segmented = true;
        }
    }

    /// Computes the silhouette statistics, the bucketed boundary pixels and the contour
    /// samples of `mask`; sets `usable` when at least `min_area` pixels are subject.
    pub fn prepare(&mut self, min_area: usize) {
        // The clean-up may reach one row beyond the segmented region.
        let rows = (
            self.region.1.saturating_sub(1),
            (self.region.3 + 1).min(self.height),
        );
        let stats = self
            .segmented
            .then(|| mask_stats(&self.mask, self.width, rows));
        self.prepare_with(stats, min_area);
    }

    /// [`prepare`](Self::prepare) with the mask's statistics known (`None`: no mask).
    fn prepare_with(&mut self, stats: Option<MaskStats>, min_area: usize) {
        let Some(stats) = stats else {
            self.usable = false;
            return;
        };
        let (w, h) = (self.width, self.height);
        // Forget the last frame's boundary normals.
        let (px0, py0, px1, py1) = self.bbox;
        for y in py0..py1.min(h) {
            self.normals[y * w + px0..y * w + px1.min(w)].fill([0, 0]);
        }
        let n = stats.area;
        self.area = n;
        self.samples.clear();
        if n < min_area.max(1) {
            self.usable = false;
            self.bbox = (0, 0, 0, 0);
            return;
        }
        let (x0, y0, x1, y1) = stats.bbox;
        self.centroid = stats.centroid;
        self.bbox = (x0, y0, x1, y1);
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

    /// The outline pixel the line from `from` along `normal` (a unit image vector) crosses
    /// first within `max_px`, walking outwards from a point inside the silhouette and inwards
    /// from one outside: the crossing a model outline point with outward normal `normal`
    /// belongs to. `None` when there is none in reach, or its outward normal disagrees
    /// (cosine below `min_cos`). The nearest outline pixel is often the wrong one: a model
    /// limb edge a few pixels inside a thin image limb is nearest to the limb's far edge.
    pub fn outline_along(
        &self,
        from: DVec2,
        normal: DVec2,
        min_cos: f64,
        max_px: f64,
    ) -> Option<(usize, usize)> {
        let pixel = |p: DVec2| (p.x.floor() as isize, p.y.floor() as isize);
        let mut prev = pixel(from);
        let mut prev_inside = self.inside(prev.0, prev.1);
        let dir = if prev_inside { normal } else { -normal };
        // Half-pixel steps visit every pixel the line passes through but those it only clips
        // at a corner; the outline pixel is then looked for beside the crossing.
        let steps = (max_px.max(0.0) * 2.0) as usize;
        for k in 1..=steps {
            let q = pixel(from + dir * (k as f64 * 0.5));
            if q == prev {
                continue;
            }
            let inside = self.inside(q.0, q.1);
            if inside != prev_inside {
                let (x, y) = if inside { q } else { prev };
                return [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]
                    .into_iter()
                    .map(|(dx, dy)| (x + dx, y + dy))
                    .filter(|&(x, y)| x >= 0 && y >= 0)
                    .map(|(x, y)| (x as usize, y as usize))
                    .find(|&(x, y)| {
                        self.normal_at(x, y)
                            .is_some_and(|n| n.dot(normal) >= min_cos)
                    });
            }
            prev = q;
            prev_inside = inside;
        }
        None
    }

    /// The outward normal of the silhouette at boundary pixel (x, y) of this frame (as
    /// [`prepare`](Self::prepare) computed it), or an edge's direction (up to sign) at an
    /// edge pixel; `None` elsewhere or where undefined.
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

    /// The ray through the silhouette's outline at its boundary pixel (x, y), whose outward
    /// unit normal is `normal`: half a pixel out from the pixel's centre, where the edge
    /// between it (a subject pixel) and the one beside it lies. Through the centre, every
    /// outline would sit half a pixel inside the silhouette.
    pub fn outline_ray(&self, x: usize, y: usize, normal: DVec2) -> Option<PluckerLine> {
        let dirs = self.raster.dirs();
        let at = |x: usize, y: usize| dirs.get(y * self.width + x).copied();
        let centre = at(x, y)?;
        let (ox, oy) = (0.5 * normal.x, 0.5 * normal.y);
        // The neighbours the offset leans towards (the pixel itself at the image's border).
        let nx = if ox >= 0.0 {
            (x + 1).min(self.width - 1)
        } else {
            x.saturating_sub(1)
        };
        let ny = if oy >= 0.0 {
            (y + 1).min(self.height - 1)
        } else {
            y.saturating_sub(1)
        };
        let (across, down) = (at(nx, y)?, at(x, ny)?);
        let d = centre + (across - centre) * ox.abs() as f32 + (down - centre) * oy.abs() as f32;
        let dir = self.camera_to_world * DVec3::new(d.x as f64, d.y as f64, d.z as f64);
        PluckerLine::from_point_direction(self.camera.centre(), dir)
    }

    /// How the model `shapes` agree with this frame: their silhouette overlap (see
    /// [`overlap`](Self::overlap)) and how many of the skin outline samples they explain.
    pub fn agreement(&self, shapes: &[PlacedShape], step: usize) -> ViewAgreement {
        let p = self.raster.prepare(shapes);
        ViewAgreement {
            overlap: self.overlap_of(&p, step),
            skin_explained: self.skin_explained(&p),
            skin_samples: self.skin_samples.len() as u32,
        }
    }

    /// Silhouette overlap of the model `shapes` with `mask`, sampling every `step`-th pixel of
    /// both boxes: intersection over union in [0, 1] (0 when either is empty).
    pub fn overlap(&self, shapes: &[PlacedShape], step: usize) -> f64 {
        self.overlap_of(&self.raster.prepare(shapes), step)
    }

    /// [`overlap`](Self::overlap) of shapes already prepared for this camera.
    fn overlap_of(&self, p: &Prepared, step: usize) -> f64 {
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
                let model = in_box && self.raster.covers(p, i);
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

    /// How many of this frame's skin outline samples the prepared model explains: the pixel
    /// just inside the skin region (against the sample's outward normal) shows one of the
    /// model's skin parts (head, forearm, hand) nearest the camera. A forearm held in front
    /// of the torso barely changes the silhouette, but its skin does not look like the shirt.
    fn skin_explained(&self, p: &Prepared) -> u32 {
        let mut explained = 0;
        for s in &self.skin_samples {
            let x = s.x as f64 + 0.5 - SKIN_PROBE_PX * s.normal.x;
            let y = s.y as f64 + 0.5 - SKIN_PROBE_PX * s.normal.y;
            if x < 0.0 || y < 0.0 || x >= self.width as f64 || y >= self.height as f64 {
                continue;
            }
            let i = y as usize * self.width + x as usize;
            let skin = self
                .raster
                .hit(p, i)
                .is_some_and(|(_, _, part)| part.is_skin());
            explained += u32::from(skin);
        }
        explained
    }
}

/// How a model pose agrees with one view ([`ViewEvidence::agreement`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ViewAgreement {
    /// Silhouette overlap, intersection over union in [0, 1].
    pub overlap: f64,
    /// Skin outline samples the model's skin parts explain.
    pub skin_explained: u32,
    /// Skin outline samples in the view (none without chroma, or with no skin in sight).
    pub skin_samples: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::BodyPart;

    /// The default rig's first view with `inside(x, y)` as its silhouette, prepared.
    fn view_with(inside: impl Fn(usize, usize) -> bool) -> ViewEvidence {
        let rig = rig_config::default_rig().unwrap();
        let mut view = ViewEvidence::new(&rig, 0);
        let (w, h) = (view.width(), view.height());
        let mask: Vec<u8> = (0..w * h)
            .map(|i| if inside(i % w, i / w) { 255 } else { 0 })
            .collect();
        view.set_mask(&mask);
        view.prepare(1);
        view
    }

    /// A square patch of skin (columns and rows 300..340) inside a large silhouette: its
    /// outline pixels with outward normals, as the skin detector gives them.
    fn square_skin_outline() -> Vec<EdgePixel> {
        let mut outline = Vec::new();
        for k in 300..340u16 {
            outline.push(EdgePixel {
                x: k,
                y: 300,
                normal: [0, -127],
            });
            outline.push(EdgePixel {
                x: k,
                y: 339,
                normal: [0, 127],
            });
            outline.push(EdgePixel {
                x: 300,
                y: k,
                normal: [-127, 0],
            });
            outline.push(EdgePixel {
                x: 339,
                y: k,
                normal: [127, 0],
            });
        }
        outline
    }

    #[test]
    fn skin_is_explained_by_a_skin_part_in_front_not_by_the_shirt_or_one_hidden_behind_it() {
        let mut view = view_with(|x, y| (200..440).contains(&x) && (150..450).contains(&y));
        view.accept_skin(&square_skin_outline());
        let samples = view.skin_samples().len() as u32;
        assert!(samples >= 20, "{samples} skin samples");
        // A sphere of 20 cm on the ray through the patch's centre, 3 m out: about 80 px across
        // on the default rig's camera, covering the 40 px patch.
        let ray = view.camera.unproject(DVec2::new(320.0, 320.0));
        let sphere = |part, depth: f64| PlacedShape {
            part,
            joint: 0,
            kind: crate::body::ShapeKind::Sphere {
                centre: ray.origin + ray.direction * depth,
                radius: 0.2,
            },
            rotation: DMat3::IDENTITY,
        };
        let agreement = |shapes: &[PlacedShape]| view.agreement(shapes, 2);
        let hand = agreement(&[sphere(BodyPart::Hand, 3.0)]);
        assert_eq!((hand.skin_explained, hand.skin_samples), (samples, samples));
        // The same place, but shirt; or the hand behind the torso.
        let torso = agreement(&[sphere(BodyPart::Torso, 3.0)]);
        assert_eq!(torso.skin_explained, 0);
        let hidden = agreement(&[sphere(BodyPart::Hand, 3.5), sphere(BodyPart::Torso, 3.0)]);
        assert_eq!(hidden.skin_explained, 0);
        // Elsewhere in the silhouette.
        let ray = view.camera.unproject(DVec2::new(240.0, 200.0));
        let away = PlacedShape {
            kind: crate::body::ShapeKind::Sphere {
                centre: ray.origin + ray.direction * 3.0,
                radius: 0.2,
            },
            ..sphere(BodyPart::Hand, 3.0)
        };
        assert_eq!(agreement(&[away]).skin_explained, 0);
        // The overlap is the one `overlap` gives.
        assert_eq!(
            hand.overlap,
            view.overlap(&[sphere(BodyPart::Hand, 3.0)], 2)
        );
    }

    #[test]
    fn a_model_edge_inside_a_thin_limb_finds_its_own_edge_not_the_nearest() {
        // An image limb 8 px wide (columns 100..108); a model right edge (normal +x) 2.5 px
        // inside its left edge, 4.5 px from its right one.
        let view = view_with(|x, y| (100..108).contains(&x) && (100..300).contains(&y));
        let from = DVec2::new(102.5, 200.5);
        let (_, (nx, _)) = view.boundary.lookup(102, 200).unwrap();
        assert_eq!(nx, 100, "the nearest outline pixel is the far (left) edge");
        let right = DVec2::X;
        assert_eq!(view.outline_along(from, right, 0.5, 6.0), Some((107, 200)));
        // Out of reach, or facing the other way: none.
        assert_eq!(view.outline_along(from, right, 0.5, 3.0), None);
        assert_eq!(view.outline_along(from, DVec2::Y, 0.5, 6.0), None);
    }

    #[test]
    fn a_model_edge_between_two_limbs_walks_inwards_to_its_own() {
        // Two limbs (columns 100..108 and 112..120); a model right edge in the gap, nearer
        // the second limb's left edge than the first limb's right edge.
        let view = view_with(|x, y| {
            ((100..108).contains(&x) || (112..120).contains(&x)) && (100..300).contains(&y)
        });
        let from = DVec2::new(110.8, 150.5);
        assert_eq!(
            view.outline_along(from, DVec2::X, 0.5, 6.0),
            Some((107, 150))
        );
    }

    #[test]
    fn an_outline_ray_passes_between_the_subject_pixel_and_the_background() {
        // Subject pixels left of column 300: the outline is the line x = 300 in pixel
        // coordinates, half a pixel right of the boundary pixels' centres (column 299).
        let view = view_with(|x, y| x < 300 && (100..300).contains(&y));
        let pixel_of = |line: PluckerLine| {
            let point = line.closest_point_to_origin() + line.direction * 4.0;
            view.camera.project(point).unwrap()
        };
        let centre = pixel_of(view.ray(299, 200).unwrap());
        let outline = pixel_of(
            view.outline_ray(299, 200, view.normal_at(299, 200).unwrap())
                .unwrap(),
        );
        assert!(
            (centre.x - 299.5).abs() < 0.02,
            "the pixel's centre: {centre}"
        );
        assert!((outline.x - 300.0).abs() < 0.02, "the outline: {outline}");
        assert!(
            (outline.y - 200.5).abs() < 0.02,
            "along the outline: {outline}"
        );
    }

    #[test]
    fn a_slanted_outline_is_found_and_its_normal_agrees() {
        // A band slanted at 45°: x − y within 0..10 (columns right of the diagonal).
        let view = view_with(|x, y| {
            let d = x as i64 - y as i64;
            (0..10).contains(&d) && (100..300).contains(&y)
        });
        let normal = DVec2::new(1.0, -1.0).normalize();
        // Inside the band near its lower-left edge, looking for the upper-right one.
        let from = DVec2::new(202.0, 200.5);
        let (x, y) = view.outline_along(from, normal, 0.5, 12.0).unwrap();
        assert!(view.normal_at(x, y).unwrap().dot(normal) >= 0.5);
        let d = x as i64 - y as i64;
        assert!((7..10).contains(&d), "found ({x}, {y}), x − y = {d}");
    }
}
