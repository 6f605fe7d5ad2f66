//! Rendering one camera's view: the precomputed background (with illumination gain), soft
//! floor shadows, the subject's shapes ray-cast per pixel inside their screen bounding boxes,
//! sensor noise last. Writes the frame in the camera's pixel format and the exact foreground
//! mask (pixel centres covered by a shape). All buffers are owned by the caller: no allocation.

use super::random::NoiseTable;
use super::scene::Scene;
use crate::body::{BodyPart, PlacedShape, ShapeKind};
use crate::capture::pixels::rgb_to_yuv;
use crate::capture::FrameFormat;
use crate::geometry::PinholeCamera;
use glam::{DVec2, Mat3, Vec2, Vec3};
use rig_config::PixelFormat;

/// Most shapes a body may have (the default humanoid has 15).
pub const MAX_SHAPES: usize = 32;

/// Clothing colours, BT.601 YUV per body part. Chosen close to the room's colours (shirt
/// near the wall paint, trousers near the floor tiles), so colour alone cannot separate them.
#[derive(Debug, Clone, Copy)]
pub struct Clothing {
    /// Shirt (torso, upper arms).
    pub shirt: [f32; 3],
    /// Trousers (pelvis, thighs, shanks).
    pub trousers: [f32; 3],
    /// Skin (head, forearms, hands).
    pub skin: [f32; 3],
    /// Shoes.
    pub shoes: [f32; 3],
}

impl Default for Clothing {
    fn default() -> Self {
        Clothing {
            shirt: rgb_to_yuv(150.0, 152.0, 140.0),
            trousers: rgb_to_yuv(92.0, 90.0, 98.0),
            skin: rgb_to_yuv(196.0, 156.0, 128.0),
            shoes: rgb_to_yuv(52.0, 48.0, 46.0),
        }
    }
}

impl Clothing {
    fn colour(&self, part: BodyPart) -> [f32; 3] {
        match part {
            BodyPart::Torso | BodyPart::UpperArm => self.shirt,
            BodyPart::Pelvis | BodyPart::Thigh | BodyPart::Shank => self.trousers,
            BodyPart::Head | BodyPart::Forearm | BodyPart::Hand => self.skin,
            BodyPart::Foot => self.shoes,
        }
    }
}

/// A soft dark patch on the floor: (x, z) centre, σ (metres) and strength (0–1).
#[derive(Debug, Clone, Copy)]
pub struct ShadowBlob {
    /// Centre on the floor, world (x, z), metres.
    pub centre: Vec2,
    /// Gaussian radius, metres.
    pub sigma: f32,
    /// Darkening at the centre, 0–1.
    pub strength: f32,
}

/// One camera's precomputed view: pixel rays, the background in the camera's format, and
/// floor coordinates for shadows.
pub struct CameraView {
    /// The camera.
    pub camera: PinholeCamera,
    /// Frame size and format.
    pub format: FrameFormat,
    dirs: Vec<Vec3>,
    /// Background frame in the camera's pixel format, before illumination gain and noise.
    background: Vec<u8>,
    floor: Vec<Vec2>,
    rotation: Mat3,
    translation: Vec3,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    /// Extra screen margin for bounding boxes when the lens distorts, pixels.
    margin: f32,
}

impl CameraView {
    /// Ray-casts `scene` once for every pixel of `camera`.
    pub fn new(camera: PinholeCamera, pixel_format: PixelFormat, scene: &Scene) -> Self {
        let format = FrameFormat {
            width: camera.width,
            height: camera.height,
            pixel_format,
        };
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut dirs = Vec::with_capacity(w * h);
        let mut floor = Vec::with_capacity(w * h);
        let mut yuv = Vec::with_capacity(w * h);
        let origin = camera.centre().as_vec3();
        let cam_to_world = camera.camera_to_world.matrix3.as_mat3();
        for y in 0..h {
            for x in 0..w {
                let n = camera.pixel_to_normalized(DVec2::new(x as f64 + 0.5, y as f64 + 0.5));
                let d = Vec3::new(n.x as f32, n.y as f32, 1.0).normalize();
                dirs.push(d);
                let hit = scene.cast(origin, cam_to_world * d);
                floor.push(hit.floor.unwrap_or(Vec2::NAN));
                yuv.push(hit.yuv);
            }
        }
        let background = pack(&format, &yuv);
        let k = &camera.intrinsics;
        let margin = if k.distortion.is_zero() {
            2.0
        } else {
            4.0 + 0.1 * w.max(h) as f32
        };
        CameraView {
            rotation: camera.world_to_camera.matrix3.as_mat3(),
            translation: camera.world_to_camera.translation.as_vec3(),
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
            margin,
            camera,
            format,
            dirs,
            background,
            floor,
        }
    }

    /// The empty scene as this camera sees it, in its pixel format, before gain and noise.
    pub fn background(&self) -> &[u8] {
        &self.background
    }

    fn to_camera(&self, p: glam::DVec3) -> Vec3 {
        self.rotation * p.as_vec3() + self.translation
    }

    /// Screen rectangle (x0, y0, x1, y1), exclusive ends, covering a camera-space sphere.
    fn sphere_rect(&self, c: Vec3, r: f32) -> Option<(usize, usize, usize, usize)> {
        let (w, h) = (self.format.width as f32, self.format.height as f32);
        if c.z + r <= 0.0 {
            return None;
        }
        if c.z - r <= 0.05 {
            return Some((0, 0, w as usize, h as usize));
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
}

/// Packs per-pixel YUV into a frame (YUYV pairs share averaged chroma; GREY keeps luma).
fn pack(format: &FrameFormat, yuv: &[[f32; 3]]) -> Vec<u8> {
    let b = |v: f32| v.round().clamp(0.0, 255.0) as u8;
    match format.pixel_format {
        PixelFormat::Grey => yuv.iter().map(|p| b(p[0])).collect(),
        PixelFormat::Yuyv => {
            let mut out = Vec::with_capacity(yuv.len() * 2);
            for pair in yuv.chunks(2) {
                let (a, c) = (pair[0], *pair.get(1).unwrap_or(&pair[0]));
                out.extend_from_slice(&[
                    b(a[0]),
                    b((a[1] + c[1]) / 2.0),
                    b(c[0]),
                    b((a[2] + c[2]) / 2.0),
                ]);
            }
            out
        }
    }
}

/// A shape in camera coordinates (f32), with its screen rectangle.
#[derive(Debug, Clone, Copy)]
struct CamShape {
    kind: CamKind,
    colour: [f32; 3],
    rect: (usize, usize, usize, usize),
}

#[derive(Debug, Clone, Copy)]
enum CamKind {
    Sphere { c: Vec3, r: f32 },
    Capsule { a: Vec3, b: Vec3, r: f32 },
    Box { c: Vec3, rot_t: Mat3, h: Vec3 },
}

/// Per-frame inputs besides the shapes.
pub struct Lighting {
    /// Global luma gain (illumination drift), around 1.
    pub gain: f32,
    /// Unit direction towards the light, world coordinates.
    pub light: Vec3,
    /// Soft floor shadows.
    pub shadows: [Option<ShadowBlob>; 3],
}

/// How a frame looks, besides the subject's pose: clothing, light and noise.
pub struct Look<'a> {
    /// Clothing colours.
    pub clothing: &'a Clothing,
    /// Illumination and shadows.
    pub lighting: Lighting,
    /// The sensor-noise table.
    pub noise: &'a NoiseTable,
    /// Where in the table this frame's noise starts.
    pub noise_offset: usize,
}

/// Renders `shapes` into `out` (a full frame) and the exact foreground `mask` (255 = subject).
pub fn render(
    view: &CameraView,
    shapes: &[PlacedShape],
    look: &Look<'_>,
    out: &mut [u8],
    mask: &mut [u8],
) {
    let (clothing, lighting) = (look.clothing, &look.lighting);
    let w = view.format.width as usize;
    let h = view.format.height as usize;
    let yuyv = view.format.pixel_format == PixelFormat::Yuyv;
    let bpp = view.format.pixel_format.bytes_per_pixel();
    let out = &mut out[..w * h * bpp];
    let mask = &mut mask[..w * h];
    // Background with the illumination gain on luma (fixed point, 8 fractional bits) and the
    // sensor noise, in one pass; subject pixels get the same noise samples when drawn.
    let noise = look.noise.slice(look.noise_offset, out.len());
    let full = noise.len() == out.len();
    let gain = (lighting.gain.clamp(0.0, 4.0) * 256.0) as i32;
    // Branch-free i32 arithmetic in simple zipped loops, so the compiler vectorises them.
    if !full {
        // Frames larger than the noise table: plain copy here, noise added at the end.
        out.copy_from_slice(&view.background);
    } else if yuyv {
        for ((o, b), n) in out
            .chunks_exact_mut(2)
            .zip(view.background.chunks_exact(2))
            .zip(noise.chunks_exact(2))
        {
            let y = ((b[0] as i32 * gain) >> 8) + n[0] as i32;
            let c = b[1] as i32 + n[1] as i32;
            o[0] = y.clamp(0, 255) as u8;
            o[1] = c.clamp(0, 255) as u8;
        }
    } else {
        for ((o, &b), &n) in out.iter_mut().zip(&view.background).zip(noise) {
            let y = ((b as i32 * gain) >> 8) + n as i32;
            *o = y.clamp(0, 255) as u8;
        }
    }
    let noise_at = |i: usize| if full { noise[i] as f32 } else { 0.0 };
    mask.fill(0);
    shade_shadows(view, lighting, out, bpp);

    // Shapes in camera coordinates with screen rectangles.
    let mut cam = [CamShape {
        kind: CamKind::Sphere {
            c: Vec3::ZERO,
            r: 0.0,
        },
        colour: [0.0; 3],
        rect: (0, 0, 0, 0),
    }; MAX_SHAPES];
    let mut n = 0;
    let (mut ux0, mut uy0, mut ux1, mut uy1) = (w, h, 0, 0);
    for s in shapes.iter().take(MAX_SHAPES) {
        let (kind, bc, br) = match s.kind {
            ShapeKind::Sphere { centre, radius } => {
                let c = view.to_camera(centre);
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
                let (a, b) = (view.to_camera(a), view.to_camera(b));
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
                let c = view.to_camera(centre);
                let rot = view.rotation * s.rotation.as_mat3();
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
        if let Some(rect) = view.sphere_rect(bc, br) {
            cam[n] = CamShape {
                kind,
                colour: clothing.colour(s.part),
                rect,
            };
            n += 1;
            ux0 = ux0.min(rect.0);
            uy0 = uy0.min(rect.1);
            ux1 = ux1.max(rect.2);
            uy1 = uy1.max(rect.3);
        }
    }
    let cam = &cam[..n];
    let light_cam = (view.rotation * lighting.light).normalize_or_zero();
    let lgain = lighting.gain;
    let shade_pixel = |i: usize| -> Option<[f32; 3]> {
        let d = view.dirs[i];
        let (x, y) = (i % w, i / w);
        let mut best = f32::INFINITY;
        let mut hit: Option<(Vec3, [f32; 3])> = None;
        for s in cam {
            let (x0, y0, x1, y1) = s.rect;
            if x < x0 || x >= x1 || y < y0 || y >= y1 {
                continue;
            }
            if let Some((t, normal)) = intersect(&s.kind, d, best) {
                best = t;
                hit = Some((normal, s.colour));
            }
        }
        hit.map(|(normal, c)| {
            // Ambient plus Lambert; chroma follows the shading towards grey.
            let k = (0.55 + 0.45 * normal.dot(light_cam).max(0.0)) * lgain;
            [
                c[0] * k,
                128.0 + (c[1] - 128.0) * k,
                128.0 + (c[2] - 128.0) * k,
            ]
        })
    };
    let byte = |v: f32| v.round().clamp(0.0, 255.0) as u8;
    if ux1 > ux0 && uy1 > uy0 {
        for y in uy0..uy1 {
            if yuyv {
                let mut x = ux0 & !1;
                while x < ux1 {
                    let i0 = y * w + x;
                    let a = shade_pixel(i0);
                    let b = if x + 1 < w { shade_pixel(i0 + 1) } else { None };
                    if a.is_some() || b.is_some() {
                        let o = i0 * 2;
                        let (bg_u, bg_v) = (
                            out[o + 1] as f32 - noise_at(o + 1),
                            out[o + 3] as f32 - noise_at(o + 3),
                        );
                        let ua = a.map_or(bg_u, |c| c[1]);
                        let va = a.map_or(bg_v, |c| c[2]);
                        let ub = b.map_or(bg_u, |c| c[1]);
                        let vb = b.map_or(bg_v, |c| c[2]);
                        if let Some(c) = a {
                            out[o] = byte(c[0] + noise_at(o));
                            mask[i0] = 255;
                        }
                        if let Some(c) = b {
                            out[o + 2] = byte(c[0] + noise_at(o + 2));
                            mask[i0 + 1] = 255;
                        }
                        out[o + 1] = byte((ua + ub) * 0.5 + noise_at(o + 1));
                        out[o + 3] = byte((va + vb) * 0.5 + noise_at(o + 3));
                    }
                    x += 2;
                }
            } else {
                for x in ux0..ux1 {
                    let i = y * w + x;
                    if let Some(c) = shade_pixel(i) {
                        out[i] = byte(c[0] + noise_at(i));
                        mask[i] = 255;
                    }
                }
            }
        }
    }
    if !full {
        look.noise.add_to(out, look.noise_offset);
    }
}

/// Darkens floor pixels under the shadow blobs: a smooth compact falloff
/// 1 − strength·(1 − d²/R²)² within R = 2.5σ of each blob's centre (cheaper than a Gaussian).
fn shade_shadows(view: &CameraView, lighting: &Lighting, out: &mut [u8], bpp: usize) {
    let w = view.format.width as usize;
    let h = view.format.height as usize;
    for b in lighting.shadows.iter().flatten() {
        let reach = 2.5 * b.sigma;
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0usize, 0usize);
        for (dx, dz) in [
            (-reach, -reach),
            (reach, -reach),
            (-reach, reach),
            (reach, reach),
        ] {
            let p = glam::DVec3::new((b.centre.x + dx) as f64, 0.0, (b.centre.y + dz) as f64);
            match view.camera.project(p) {
                Some(px) => {
                    x0 = x0.min(px.x.floor().clamp(0.0, w as f64) as usize);
                    y0 = y0.min(px.y.floor().clamp(0.0, h as f64) as usize);
                    x1 = x1.max((px.x.ceil().clamp(0.0, w as f64) as usize + 1).min(w));
                    y1 = y1.max((px.y.ceil().clamp(0.0, h as f64) as usize + 1).min(h));
                }
                None => (x0, y0, x1, y1) = (0, 0, w, h),
            }
        }
        let r2 = reach * reach;
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * w + x;
                // NaN floor coordinates (not floor) fail the comparison and are skipped.
                let d2 = (view.floor[i] - b.centre).length_squared();
                if d2 < r2 {
                    let k = 1.0 - d2 / r2;
                    let factor = 1.0 - b.strength * k * k;
                    let o = i * bpp;
                    out[o] = (out[o] as f32 * factor) as u8;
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
                let ta = sphere_hit(a, r, d);
                let tb = sphere_hit(b, r, d);
                t = match (ta, tb) {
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
