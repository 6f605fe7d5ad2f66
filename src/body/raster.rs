//! Rasterising body shapes into a camera: one ray per pixel centre (lens distortion included),
//! each shape tested only inside its screen bounding box. The simulator renders the subject
//! with it; the tracker projects its model silhouette with it (the level set's shape prior).
//! Nothing here allocates after construction.

use super::{BodyPart, PlacedShape, ShapeKind};
use crate::geometry::PinholeCamera;
use glam::{DVec2, DVec3, Mat3, Vec3};

/// Most shapes a body may have (the default humanoid has 15).
pub const MAX_SHAPES: usize = 32;

/// A screen rectangle (x0, y0, x1, y1) with exclusive ends, pixels.
pub type Rect = (usize, usize, usize, usize);

/// A shape in camera coordinates (f32) with its screen rectangle.
#[derive(Debug, Clone, Copy)]
pub struct RasterShape {
    kind: CamKind,
    /// The body part (for colours and per-part results).
    pub part: BodyPart,
    /// Screen rectangle that contains the shape's projection.
    pub rect: Rect,
}

#[derive(Debug, Clone, Copy)]
enum CamKind {
    Sphere { c: Vec3, r: f32 },
    Capsule { a: Vec3, b: Vec3, r: f32 },
    Box { c: Vec3, rot_t: Mat3, h: Vec3 },
}

impl RasterShape {
    const EMPTY: RasterShape = RasterShape {
        kind: CamKind::Sphere {
            c: Vec3::ZERO,
            r: 0.0,
        },
        part: BodyPart::Pelvis,
        rect: (0, 0, 0, 0),
    };
}

/// Per-pixel rays and projection constants of one camera.
pub struct ShapeRaster {
    width: usize,
    height: usize,
    dirs: Vec<Vec3>,
    rotation: Mat3,
    translation: Vec3,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    /// Extra screen margin for bounding boxes when the lens distorts, pixels.
    margin: f32,
}

/// Shapes prepared for one frame: camera-space shapes and the union of their rectangles.
pub struct Prepared {
    shapes: [RasterShape; MAX_SHAPES],
    count: usize,
    /// Union of the shapes' screen rectangles (empty when nothing is visible).
    pub union: Rect,
}

impl Prepared {
    /// The prepared shapes.
    pub fn shapes(&self) -> &[RasterShape] {
        &self.shapes[..self.count]
    }
}

impl ShapeRaster {
    /// Rays through every pixel centre of `camera` (undistorted), in camera coordinates.
    pub fn new(camera: &PinholeCamera) -> Self {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut dirs = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let n = camera.pixel_to_normalized(DVec2::new(x as f64 + 0.5, y as f64 + 0.5));
                dirs.push(Vec3::new(n.x as f32, n.y as f32, 1.0).normalize());
            }
        }
        let k = &camera.intrinsics;
        ShapeRaster {
            width: w,
            height: h,
            dirs,
            rotation: camera.world_to_camera.matrix3.as_mat3(),
            translation: camera.world_to_camera.translation.as_vec3(),
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
            margin: if k.distortion.is_zero() {
                2.0
            } else {
                4.0 + 0.1 * w.max(h) as f32
            },
        }
    }

    /// The unit ray of every pixel, camera coordinates, row-major.
    pub fn dirs(&self) -> &[Vec3] {
        &self.dirs
    }

    /// World → camera rotation.
    pub fn rotation(&self) -> Mat3 {
        self.rotation
    }

    fn to_camera(&self, p: DVec3) -> Vec3 {
        self.rotation * p.as_vec3() + self.translation
    }

    /// Screen rectangle covering a camera-space sphere.
    fn sphere_rect(&self, c: Vec3, r: f32) -> Option<Rect> {
        let (w, h) = (self.width as f32, self.height as f32);
        if c.z + r <= 0.0 {
            return None;
        }
        if c.z - r <= 0.05 {
            return Some((0, 0, self.width, self.height));
        }
        let u = self.fx * c.x / c.z + self.cx;
        let v = self.fy * c.y / c.z + self.cy;
        let ru = self.fx * r / (c.z - r) * 1.05 + self.margin;
        let rv = self.fy * r / (c.z - r) * 1.05 + self.margin;
        let x0 = (u - ru).floor().clamp(0.0, w);
        let x1 = (u + ru).ceil().clamp(0.0, w);
        let y0 = (v - rv).floor().clamp(0.0, h);
        let y1 = (v + rv).ceil().clamp(0.0, h);
        (x1 > x0 && y1 > y0).then_some((x0 as usize, y0 as usize, x1 as usize, y1 as usize))
    }

    /// Moves `shapes` into camera coordinates and bounds them on screen.
    pub fn prepare(&self, shapes: &[PlacedShape]) -> Prepared {
        let mut p = Prepared {
            shapes: [RasterShape::EMPTY; MAX_SHAPES],
            count: 0,
            union: (self.width, self.height, 0, 0),
        };
        for s in shapes.iter().take(MAX_SHAPES) {
            let (kind, bc, br) = match s.kind {
                ShapeKind::Sphere { centre, radius } => {
                    let c = self.to_camera(centre);
                    (
                        CamKind::Sphere {
                            c,
                            r: radius as f32,
                        },
                        c,
                        radius as f32,
                    )
                }
                ShapeKind::Capsule { a, b, radius } => {
                    let (a, b) = (self.to_camera(a), self.to_camera(b));
                    let r = radius as f32;
                    (
                        CamKind::Capsule { a, b, r },
                        (a + b) * 0.5,
                        (a - b).length() * 0.5 + r,
                    )
                }
                ShapeKind::Box {
                    centre,
                    half_extents,
                } => {
                    let c = self.to_camera(centre);
                    let rot = self.rotation * s.rotation.as_mat3();
                    let he = half_extents.as_vec3();
                    (
                        CamKind::Box {
                            c,
                            rot_t: rot.transpose(),
                            h: he,
                        },
                        c,
                        he.length(),
                    )
                }
            };
            if let Some(rect) = self.sphere_rect(bc, br) {
                p.shapes[p.count] = RasterShape {
                    kind,
                    part: s.part,
                    rect,
                };
                p.count += 1;
                p.union = (
                    p.union.0.min(rect.0),
                    p.union.1.min(rect.1),
                    p.union.2.max(rect.2),
                    p.union.3.max(rect.3),
                );
            }
        }
        if p.count == 0 {
            p.union = (0, 0, 0, 0);
        }
        p
    }

    /// The nearest shape hit by the ray of pixel `i`: distance, outward normal (camera
    /// coordinates) and part.
    pub fn hit(&self, prepared: &Prepared, i: usize) -> Option<(f32, Vec3, BodyPart)> {
        let d = self.dirs[i];
        let (x, y) = (i % self.width, i / self.width);
        let mut best = f32::INFINITY;
        let mut hit = None;
        for s in prepared.shapes() {
            let (x0, y0, x1, y1) = s.rect;
            if x < x0 || x >= x1 || y < y0 || y >= y1 {
                continue;
            }
            if let Some((t, normal)) = intersect(&s.kind, d, best) {
                best = t;
                hit = Some((t, normal, s.part));
            }
        }
        hit
    }

    /// True when the ray of pixel `i` meets any shape: [`hit`](Self::hit) without looking for
    /// the nearest (it stops at the first), for silhouettes and overlaps.
    pub fn covers(&self, prepared: &Prepared, i: usize) -> bool {
        let d = self.dirs[i];
        let (x, y) = (i % self.width, i / self.width);
        prepared.shapes().iter().any(|s| {
            let (x0, y0, x1, y1) = s.rect;
            x >= x0 && x < x1 && y >= y0 && y < y1 && intersect(&s.kind, d, f32::INFINITY).is_some()
        })
    }

    /// Writes the silhouette of `shapes` into `mask` (255 inside, 0 outside).
    pub fn silhouette(&self, shapes: &[PlacedShape], mask: &mut [u8]) {
        mask.fill(0);
        let p = self.prepare(shapes);
        let (x0, y0, x1, y1) = p.union;
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * self.width + x;
                if self.covers(&p, i) {
                    mask[i] = 255;
                }
            }
        }
    }
}

/// Nearest intersection of the ray t·d (from the camera centre) with a shape, closer than
/// `limit`: distance and outward unit normal.
fn intersect(kind: &CamKind, d: Vec3, limit: f32) -> Option<(f32, Vec3)> {
    match *kind {
        CamKind::Sphere { c, r } => {
            let t = sphere_hit(c, r, d)?;
            (t < limit).then(|| (t, (d * t - c) / r))
        }
        CamKind::Capsule { a, b, r } => {
            let ba = b - a;
            let oa = -a;
            let baba = ba.dot(ba);
            let bard = ba.dot(d);
            let baoa = ba.dot(oa);
            let rdoa = d.dot(oa);
            let oaoa = oa.dot(oa);
            let qa = baba - bard * bard;
            let qb = baba * rdoa - baoa * bard;
            let qc = baba * oaoa - baoa * baoa - r * r * baba;
            let disc = qb * qb - qa * qc;
            let mut t = None;
            if disc >= 0.0 && qa > 1e-12 {
                let tc = (-qb - disc.sqrt()) / qa;
                let y = baoa + tc * bard;
                if y > 0.0 && y < baba && tc > 0.0 {
                    t = Some(tc);
                }
            }
            if t.is_none() {
                // The hemispherical caps.
                t = match (sphere_hit(a, r, d), sphere_hit(b, r, d)) {
                    (Some(x), Some(y)) => Some(x.min(y)),
                    (x, y) => x.or(y),
                };
            }
            let t = t.filter(|&t| t < limit)?;
            let p = d * t;
            let s = ((p - a).dot(ba) / baba.max(1e-12)).clamp(0.0, 1.0);
            Some((t, (p - (a + ba * s)) / r))
        }
        CamKind::Box { c, rot_t, h } => {
            let o = rot_t * (-c);
            let dl = rot_t * d;
            let inv = dl.recip();
            let t1 = (-h - o) * inv;
            let t2 = (h - o) * inv;
            let tmin = t1.min(t2);
            let tmax = t1.max(t2);
            let near = tmin.max_element();
            let far = tmax.min_element();
            if near > far || near <= 0.0 || near >= limit {
                return None;
            }
            let axis = if near == tmin.x {
                0
            } else if near == tmin.y {
                1
            } else {
                2
            };
            let mut n = Vec3::ZERO;
            n[axis] = -dl[axis].signum();
            Some((near, rot_t.transpose() * n))
        }
    }
}

fn sphere_hit(c: Vec3, r: f32, d: Vec3) -> Option<f32> {
    let b = d.dot(c);
    let disc = b * b - (c.dot(c) - r * r);
    if disc < 0.0 {
        return None;
    }
    let t = b - disc.sqrt();
    (t > 0.0).then_some(t)
}
