//! The static scene around the capture volume: a tiled floor, walls with posters, a ceiling
//! and furniture, with procedural texture. Each camera's view of it is ray-cast once at
//! start-up into a YUV background and a map of floor coordinates (for shadows).

use super::random::{hash, unit, Stream};
use crate::capture::pixels::rgb_to_yuv;
use glam::{Vec2, Vec3};

/// An axis-aligned box of furniture.
#[derive(Debug, Clone, Copy)]
struct Furniture {
    min: Vec3,
    max: Vec3,
    rgb: [f32; 3],
}

/// A poster: a coloured rectangle on a wall.
#[derive(Debug, Clone, Copy)]
struct Poster {
    /// Which wall: 0 = +x, 1 = −x, 2 = +z, 3 = −z.
    wall: usize,
    /// Horizontal range along the wall, metres.
    along: (f32, f32),
    /// Vertical range, metres.
    up: (f32, f32),
    rgb: [f32; 3],
}

/// The room.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Walls stand at x = ±half_extent and z = ±half_extent, metres.
    half_extent: f32,
    /// Ceiling height, metres.
    ceiling: f32,
    furniture: Vec<Furniture>,
    posters: Vec<Poster>,
    seed: u64,
}

/// What a background ray hit.
pub struct Hit {
    /// Colour, BT.601 YUV.
    pub yuv: [f32; 3],
    /// Floor coordinates (x, z) when the hit is on the floor.
    pub floor: Option<Vec2>,
}

impl Scene {
    /// The lab room for a capture volume whose horizontal half-size is `volume_half` metres
    /// and whose cameras stand up to `camera_radius` metres from its centre.
    pub fn lab(seed: u64, camera_radius: f32) -> Self {
        let half_extent = (camera_radius * 0.72 + 2.0).max(6.0);
        let e = half_extent;
        let furniture = vec![
            Furniture {
                min: Vec3::new(-e + 0.1, 0.0, -2.5),
                max: Vec3::new(-e + 0.7, 1.9, -1.3),
                rgb: [110.0, 78.0, 52.0],
            },
            Furniture {
                min: Vec3::new(e - 1.0, 0.0, 1.0),
                max: Vec3::new(e - 0.2, 0.75, 2.6),
                rgb: [150.0, 150.0, 145.0],
            },
            Furniture {
                min: Vec3::new(-1.5, 0.0, e - 0.8),
                max: Vec3::new(-0.6, 0.5, e - 0.2),
                rgb: [60.0, 95.0, 130.0],
            },
            Furniture {
                min: Vec3::new(1.8, 0.0, -e + 0.2),
                max: Vec3::new(3.2, 1.1, -e + 0.9),
                rgb: [125.0, 120.0, 100.0],
            },
            Furniture {
                min: Vec3::new(-e + 0.3, 0.0, 2.0),
                max: Vec3::new(-e + 0.9, 0.45, 2.6),
                rgb: [140.0, 60.0, 50.0],
            },
        ];
        let posters = vec![
            Poster {
                wall: 0,
                along: (-2.0, -0.8),
                up: (1.2, 2.0),
                rgb: [200.0, 170.0, 60.0],
            },
            Poster {
                wall: 1,
                along: (0.5, 1.7),
                up: (1.0, 2.2),
                rgb: [70.0, 120.0, 170.0],
            },
            Poster {
                wall: 2,
                along: (1.0, 2.5),
                up: (1.3, 2.1),
                rgb: [170.0, 80.0, 80.0],
            },
            Poster {
                wall: 3,
                along: (-1.5, -0.3),
                up: (0.9, 1.8),
                rgb: [90.0, 150.0, 90.0],
            },
            Poster {
                wall: 2,
                along: (-3.5, -2.8),
                up: (0.3, 2.4),
                rgb: [120.0, 118.0, 112.0],
            },
        ];
        Scene {
            half_extent,
            ceiling: 3.2,
            furniture,
            posters,
            seed,
        }
    }

    /// Smooth value noise in [0, 1] at (x, y), `scale` metres per lattice cell.
    fn value_noise(&self, x: f32, y: f32, scale: f32, salt: u64) -> f32 {
        let (x, y) = (x / scale, y / scale);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
        let corner = |i: f32, j: f32| {
            unit(hash(
                self.seed,
                Stream::Texture,
                ((x0 + i) as i64) as u64 ^ salt,
                (y0 + j) as i64 as u64,
            )) as f32
        };
        let top = corner(0.0, 0.0) * (1.0 - sx) + corner(1.0, 0.0) * sx;
        let bottom = corner(0.0, 1.0) * (1.0 - sx) + corner(1.0, 1.0) * sx;
        top * (1.0 - sy) + bottom * sy
    }

    /// Two octaves of texture around 1.0 (±`amount`).
    fn texture(&self, x: f32, y: f32, amount: f32, salt: u64) -> f32 {
        let n = 0.65 * self.value_noise(x, y, 0.35, salt)
            + 0.35 * self.value_noise(x, y, 0.07, salt ^ 0x55);
        1.0 + amount * (2.0 * n - 1.0)
    }

    fn floor_colour(&self, x: f32, z: f32) -> [f32; 3] {
        let tile = 0.6;
        let (fx, fz) = ((x / tile).rem_euclid(1.0), (z / tile).rem_euclid(1.0));
        let grout = 0.025;
        if fx < grout || fz < grout {
            return [82.0, 80.0, 76.0];
        }
        // Each tile its own shade, plus fine texture.
        let shade = 0.85
            + 0.3
                * unit(hash(
                    self.seed,
                    Stream::Texture,
                    (x / tile).floor() as i64 as u64,
                    (z / tile).floor() as i64 as u64,
                )) as f32;
        let t = self.texture(x, z, 0.12, 1) * shade;
        [118.0 * t, 110.0 * t, 98.0 * t]
    }

    fn wall_colour(&self, wall: usize, along: f32, up: f32) -> [f32; 3] {
        for p in &self.posters {
            if p.wall == wall
                && (p.along.0..p.along.1).contains(&along)
                && (p.up.0..p.up.1).contains(&up)
            {
                let t = self.texture(along, up, 0.15, 7 + wall as u64);
                return p.rgb.map(|c| c * t);
            }
        }
        // A skirting board, then painted plaster.
        if up < 0.12 {
            return [70.0, 66.0, 60.0];
        }
        let t = self.texture(along, up, 0.1, 3 + wall as u64);
        [172.0 * t, 166.0 * t, 152.0 * t]
    }

    /// Casts a ray from `origin` along unit `dir` (world coordinates).
    pub fn cast(&self, origin: Vec3, dir: Vec3) -> Hit {
        let e = self.half_extent;
        let mut best = f32::INFINITY;
        let mut colour = [128.0, 128.0, 128.0];
        let mut floor = None;
        // Furniture first; planes only count when nearer.
        for f in &self.furniture {
            if let Some((t, n)) = ray_box(origin, dir, f.min, f.max) {
                if t < best {
                    best = t;
                    let p = origin + dir * t;
                    let shade = 0.75 + 0.25 * n.y.max(0.0) + 0.1 * n.x.abs();
                    let tex = self.texture(p.x + p.z, p.y, 0.1, 11);
                    colour = f.rgb.map(|c| c * shade * tex);
                }
            }
        }
        if dir.y < -1e-6 {
            let t = -origin.y / dir.y;
            if t > 0.0 && t < best {
                let p = origin + dir * t;
                if p.x.abs() <= e && p.z.abs() <= e {
                    best = t;
                    colour = self.floor_colour(p.x, p.z);
                    floor = Some(Vec2::new(p.x, p.z));
                }
            }
        }
        if dir.y > 1e-6 {
            let t = (self.ceiling - origin.y) / dir.y;
            if t > 0.0 && t < best {
                best = t;
                let p = origin + dir * t;
                let t2 = self.texture(p.x, p.z, 0.05, 13);
                colour = [205.0 * t2, 205.0 * t2, 200.0 * t2];
            }
        }
        for (wall, axis, sign) in [
            (0usize, 0usize, 1.0f32),
            (1, 0, -1.0),
            (2, 2, 1.0),
            (3, 2, -1.0),
        ] {
            let d = dir[axis];
            if d * sign > 1e-6 {
                let t = (sign * e - origin[axis]) / d;
                if t > 0.0 && t < best {
                    let p = origin + dir * t;
                    if p.y >= 0.0 && p.y <= self.ceiling {
                        best = t;
                        let along = if axis == 0 { p.z } else { p.x };
                        colour = self.wall_colour(wall, along, p.y);
                        floor = None;
                    }
                }
            }
        }
        if best.is_finite() && floor.is_some() {
            // A floor hit survives only if nothing nearer was found after it.
            let p = origin + dir * best;
            if p.y.abs() > 1e-3 {
                floor = None;
            }
        }
        Hit {
            yuv: rgb_to_yuv(colour[0], colour[1], colour[2]),
            floor,
        }
    }
}

/// Slab test: nearest positive hit distance and outward normal.
fn ray_box(o: Vec3, d: Vec3, min: Vec3, max: Vec3) -> Option<(f32, Vec3)> {
    let inv = d.recip();
    let t1 = (min - o) * inv;
    let t2 = (max - o) * inv;
    let tmin = t1.min(t2);
    let tmax = t1.max(t2);
    let near = tmin.max_element();
    let far = tmax.min_element();
    if near > far || far <= 0.0 || near <= 0.0 {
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
    n[axis] = -d[axis].signum();
    Some((near, n))
}
