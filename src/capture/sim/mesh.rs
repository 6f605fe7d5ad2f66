//! Drawing the mesh subject in one camera: a z-buffered triangle rasteriser. Vertices are
//! projected with the camera's full model (distortion included), faces turned away from the
//! camera are skipped (the skin is closed), each triangle covers the pixels whose centres lie
//! inside it (edge functions, a shared edge counted once by the top-left rule), the nearest
//! triangle wins a pixel. Each covered triangle's shading (ambient
//! plus Lambert, the face turned towards the camera) is computed once. The buffers are the
//! caller's, sized once: nothing allocates per frame.

use crate::body::raster::Rect;
use crate::geometry::PinholeCamera;
use glam::{Vec2, Vec3};

/// Camera-space depth below which a vertex counts as behind the camera, metres.
const NEAR_M: f32 = 0.05;

/// One camera's rasterisation of one posed mesh.
pub struct MeshFrame {
    width: usize,
    height: usize,
    /// Per pixel, the winning triangle + 1 (0: none), valid inside `bbox`.
    hit: Vec<u32>,
    depth: Vec<f32>,
    /// Per vertex: pixel position and camera depth (depth ≤ [`NEAR_M`]: not drawable).
    projected: Vec<(Vec2, f32)>,
    /// Per triangle: its shading factor (ambient + Lambert), when it covers a pixel.
    shade: Vec<f32>,
    /// Pixels that may hold the subject (x0, y0, x1, y1), exclusive ends.
    bbox: Rect,
}

impl MeshFrame {
    /// Buffers for a `width` × `height` camera and a mesh of `vertices` and `triangles`.
    pub fn new(width: usize, height: usize, vertices: usize, triangles: usize) -> Self {
        MeshFrame {
            width,
            height,
            hit: vec![0; width * height],
            depth: vec![f32::INFINITY; width * height],
            projected: vec![(Vec2::ZERO, 0.0); vertices],
            shade: vec![0.0; triangles],
            bbox: (0, 0, 0, 0),
        }
    }

    /// The pixels that may hold the subject.
    pub fn bbox(&self) -> Rect {
        self.bbox
    }

    /// The triangle drawn at pixel `i` and its shading factor, if any.
    pub fn at(&self, i: usize) -> Option<(usize, f32)> {
        let t = *self.hit.get(i)?;
        (t > 0).then(|| (t as usize - 1, self.shade[t as usize - 1]))
    }

    /// Rasterises `vertices` (world, metres) joined by `triangles` as `camera` sees them, lit
    /// from `light` (unit, world).
    pub fn draw(
        &mut self,
        camera: &PinholeCamera,
        vertices: &[Vec3],
        triangles: &[[u32; 3]],
        light: Vec3,
    ) {
        let (w, h) = (self.width, self.height);
        // Forget the last frame inside its box.
        let (x0, y0, x1, y1) = self.bbox;
        for y in y0..y1 {
            self.hit[y * w + x0..y * w + x1].fill(0);
            self.depth[y * w + x0..y * w + x1].fill(f32::INFINITY);
        }
        let centre = camera.centre().as_vec3();
        let world_to_camera = camera.world_to_camera;
        let (mut bx0, mut by0, mut bx1, mut by1) = (w, h, 0usize, 0usize);
        for (p, &v) in self.projected.iter_mut().zip(vertices) {
            let c = world_to_camera.transform_point3(v.as_dvec3());
            *p = match camera.project_camera_point(c) {
                Some(px) if c.z as f32 > NEAR_M => (px.as_vec2(), c.z as f32),
                _ => (Vec2::ZERO, 0.0),
            };
        }
        for (t, tri) in triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|i| self.projected[i as usize]);
            if a.1 <= NEAR_M || b.1 <= NEAR_M || c.1 <= NEAR_M {
                continue;
            }
            let (pa, pb, pc) = (a.0, b.0, c.0);
            // Pixels whose centres (x + 0.5, y + 0.5) may lie inside.
            let lo = pa.min(pb).min(pc) - Vec2::splat(0.5);
            let hi = pa.max(pb).max(pc) - Vec2::splat(0.5);
            let (px0, py0) = (lo.x.ceil().max(0.0) as usize, lo.y.ceil().max(0.0) as usize);
            let (px1, py1) = (
                ((hi.x.floor() + 1.0).max(0.0) as usize).min(w),
                ((hi.y.floor() + 1.0).max(0.0) as usize).min(h),
            );
            if px0 >= px1 || py0 >= py1 {
                continue;
            }
            // MakeHuman's faces wind counter-clockwise seen from outside, which is clockwise
            // (negative) in the image with y down: a face that winds the other way here is
            // the far side of the body, hidden by a near one (the skin is closed), so skip it.
            let area = edge(pa, pb, pc);
            if area >= 0.0 || !area.is_finite() {
                continue;
            }
            // Swapped to positive orientation: every edge function is positive inside.
            let (pb, pc, zb, zc) = (pc, pb, c.1, b.1);
            let area = -area;
            let setup = [
                EdgeSetup::new(pb, pc),
                EdgeSetup::new(pc, pa),
                EdgeSetup::new(pa, pb),
            ];
            let inv_area = 1.0 / area;
            let mut covered = false;
            for y in py0..py1 {
                let qy = y as f32 + 0.5;
                for x in px0..px1 {
                    let q = Vec2::new(x as f32 + 0.5, qy);
                    let w0 = edge(pb, pc, q);
                    let w1 = edge(pc, pa, q);
                    let w2 = edge(pa, pb, q);
                    if !(setup[0].inside(w0) && setup[1].inside(w1) && setup[2].inside(w2)) {
                        continue;
                    }
                    covered = true;
                    let z = (w0 * a.1 + w1 * zb + w2 * zc) * inv_area;
                    let i = y * w + x;
                    if z < self.depth[i] {
                        self.depth[i] = z;
                        self.hit[i] = t as u32 + 1;
                    }
                }
            }
            if covered {
                bx0 = bx0.min(px0);
                by0 = by0.min(py0);
                bx1 = bx1.max(px1);
                by1 = by1.max(py1);
                let [va, vb, vc] = tri.map(|i| vertices[i as usize]);
                let mut n = (vb - va).cross(vc - va).normalize_or_zero();
                if n.dot(centre - va) < 0.0 {
                    n = -n;
                }
                self.shade[t] = 0.55 + 0.45 * n.dot(light).max(0.0);
            }
        }
        self.bbox = if bx1 > bx0 {
            (bx0, by0, bx1, by1)
        } else {
            (0, 0, 0, 0)
        };
    }
}

/// Twice the signed area of (a, b, c): positive when c is left of a→b.
fn edge(a: Vec2, b: Vec2, c: Vec2) -> f32 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// One edge a→b of a positively oriented triangle: whether a pixel centre exactly on it counts
/// (the top-left rule, so that an edge two triangles share belongs to exactly one of them).
#[derive(Clone, Copy)]
struct EdgeSetup {
    owns_ties: bool,
}

impl EdgeSetup {
    fn new(a: Vec2, b: Vec2) -> Self {
        let d = b - a;
        EdgeSetup {
            owns_ties: d.y < 0.0 || (d.y == 0.0 && d.x > 0.0),
        }
    }

    /// True when the edge function's value `w` puts the point inside.
    fn inside(self, w: f32) -> bool {
        w > 0.0 || (w == 0.0 && self.owns_ties)
    }
}

/// The exact mask by a plain reference rasteriser, for tests: in f64, every pixel of each
/// triangle's box tested by the signs of its three edge functions (a centre on an edge counts
/// as inside), no depth, no incremental anything. Slow, and independent of [`MeshFrame`].
pub fn reference_mask(
    camera: &PinholeCamera,
    vertices: &[Vec3],
    triangles: &[[u32; 3]],
    mask: &mut [u8],
) {
    let (w, h) = (camera.width as usize, camera.height as usize);
    mask.fill(0);
    let projected: Vec<Option<glam::DVec2>> = vertices
        .iter()
        .map(|&v| {
            let c = camera.world_to_camera.transform_point3(v.as_dvec3());
            (c.z > f64::from(NEAR_M))
                .then(|| camera.project_camera_point(c))
                .flatten()
        })
        .collect();
    let edge = |a: glam::DVec2, b: glam::DVec2, c: glam::DVec2| {
        (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
    };
    for tri in triangles {
        let [Some(a), Some(b), Some(c)] = tri.map(|i| projected[i as usize]) else {
            continue;
        };
        let lo = a.min(b).min(c);
        let hi = a.max(b).max(c);
        let x0 = (lo.x.floor() as i64 - 1).clamp(0, w as i64) as usize;
        let y0 = (lo.y.floor() as i64 - 1).clamp(0, h as i64) as usize;
        let x1 = (hi.x.ceil() as i64 + 1).clamp(0, w as i64) as usize;
        let y1 = (hi.y.ceil() as i64 + 1).clamp(0, h as i64) as usize;
        for y in y0..y1 {
            for x in x0..x1 {
                let q = glam::DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                let (e0, e1, e2) = (edge(b, c, q), edge(c, a, q), edge(a, b, q));
                let all_pos = e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0;
                let all_neg = e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0;
                if (all_pos || all_neg) && edge(a, b, c) != 0.0 {
                    mask[y * w + x] = 255;
                }
            }
        }
    }
}
