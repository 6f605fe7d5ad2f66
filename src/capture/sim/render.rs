//! Rendering one camera's view: the precomputed background (with illumination gain), soft
//! floor shadows, the subject's shapes ray-cast per pixel inside their screen bounding boxes,
//! sensor noise last. Writes the frame in the camera's pixel format and the exact foreground
//! mask (pixel centres covered by a shape). All buffers are owned by the caller: no allocation.

use super::mesh::MeshFrame;
use super::random::NoiseTable;
use super::scene::Scene;
use crate::body::raster::ShapeRaster;
use crate::body::{BodyPart, PlacedShape};
use crate::capture::pixels::rgb_to_yuv;
use crate::capture::FrameFormat;
use crate::geometry::PinholeCamera;
use crate::human::Region;
use glam::{Vec2, Vec3};
use rig_config::PixelFormat;

pub use crate::body::raster::MAX_SHAPES;

/// Clothing colours, BT.601 YUV per body part, from the rig's `sim.clothing` (whose defaults
/// are close to the room's colours, so colour alone barely separates subject from room).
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
    /// Hair (the mesh subject's scalp).
    pub hair: [f32; 3],
}

impl From<&rig_config::SimClothing> for Clothing {
    fn from(c: &rig_config::SimClothing) -> Self {
        let yuv = |[r, g, b]: [f64; 3]| rgb_to_yuv(r as f32, g as f32, b as f32);
        Clothing {
            shirt: yuv(c.shirt),
            trousers: yuv(c.trousers),
            skin: yuv(c.skin),
            shoes: yuv(c.shoes),
            hair: yuv(c.hair),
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

    fn region_colour(&self, region: Region) -> [f32; 3] {
        match region {
            Region::Shirt => self.shirt,
            Region::Trousers => self.trousers,
            Region::Skin => self.skin,
            Region::Shoes => self.shoes,
            Region::Hair => self.hair,
        }
    }
}

/// What is drawn as the subject.
#[derive(Clone, Copy)]
pub enum Drawn<'a> {
    /// The shapes of a body model, ray-cast per pixel.
    Shapes(&'a [PlacedShape]),
    /// A mesh already rasterised for this camera, and each triangle's region.
    Mesh {
        /// The rasterisation.
        frame: &'a MeshFrame,
        /// Per triangle, what it shows.
        regions: &'a [Region],
    },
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
    raster: ShapeRaster,
    /// Background frame in the camera's pixel format, before illumination gain and noise.
    background: Vec<u8>,
    floor: Vec<Vec2>,
}

impl CameraView {
    /// Ray-casts `scene` once for every pixel of `camera`.
    pub fn new(camera: PinholeCamera, pixel_format: PixelFormat, scene: &Scene) -> Self {
        let format = FrameFormat {
            width: camera.width,
            height: camera.height,
            pixel_format,
        };
        let raster = ShapeRaster::new(&camera);
        let origin = camera.centre().as_vec3();
        let cam_to_world = camera.camera_to_world.matrix3.as_mat3();
        let mut floor = Vec::with_capacity(raster.dirs().len());
        let mut yuv = Vec::with_capacity(raster.dirs().len());
        for &d in raster.dirs() {
            let hit = scene.cast(origin, cam_to_world * d);
            floor.push(hit.floor.unwrap_or(Vec2::NAN));
            yuv.push(hit.yuv);
        }
        let background = pack(&format, &yuv);
        CameraView {
            camera,
            format,
            raster,
            background,
            floor,
        }
    }

    /// The empty scene as this camera sees it, in its pixel format, before gain and noise.
    pub fn background(&self) -> &[u8] {
        &self.background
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

/// Renders the subject `drawn` into `out` (a full frame) and the exact foreground `mask`
/// (255 = subject).
pub fn render(
    view: &CameraView,
    drawn: Drawn<'_>,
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

    // Shapes in camera coordinates with screen rectangles (none when a mesh is drawn).
    let shapes = match drawn {
        Drawn::Shapes(shapes) => shapes,
        Drawn::Mesh { .. } => &[],
    };
    let prepared = view.raster.prepare(shapes);
    let (ux0, uy0, ux1, uy1) = match drawn {
        Drawn::Shapes(_) => prepared.union,
        Drawn::Mesh { frame, .. } => frame.bbox(),
    };
    let light_cam = (view.raster.rotation() * lighting.light).normalize_or_zero();
    let lgain = lighting.gain;
    // Ambient plus Lambert; chroma follows the shading towards grey.
    let lit = |c: [f32; 3], lambert: f32| {
        let k = lambert * lgain;
        [
            c[0] * k,
            128.0 + (c[1] - 128.0) * k,
            128.0 + (c[2] - 128.0) * k,
        ]
    };
    let shade_pixel = |i: usize| -> Option<[f32; 3]> {
        match drawn {
            Drawn::Shapes(_) => view.raster.hit(&prepared, i).map(|(_, normal, part)| {
                lit(
                    clothing.colour(part),
                    0.55 + 0.45 * normal.dot(light_cam).max(0.0),
                )
            }),
            Drawn::Mesh { frame, regions } => frame.at(i).map(|(t, k)| {
                let region = regions.get(t).copied().unwrap_or(Region::Skin);
                lit(clothing.region_colour(region), k)
            }),
        }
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
