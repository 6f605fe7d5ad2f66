//! The camera: a pinhole with one of OpenCV's lens models (Brown–Conrady, rational, fisheye;
//! [`rig_config::LensModel`]), OpenCV conventions: x right, y down, z forward; pixels from the
//! top-left corner.

use super::rotation::rotvec_to_mat3;
use glam::{DAffine3, DMat2, DVec2, DVec3};
use rig_config::{Distortion, Intrinsics, LensModel};

/// Newton steps of the iterative undistortion; it converges in 3–6 for lens-like distortion.
const UNDISTORT_MAX_STEPS: usize = 30;

/// A ray from a camera centre, in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// The camera centre, metres.
    pub origin: DVec3,
    /// Unit direction.
    pub direction: DVec3,
}

/// A calibrated camera: image size, intrinsics and the world → camera transform.
#[derive(Debug, Clone, PartialEq)]
pub struct PinholeCamera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal lengths, principal point and distortion.
    pub intrinsics: Intrinsics,
    /// World → camera rigid transform.
    pub world_to_camera: DAffine3,
    /// Camera → world rigid transform (the inverse, kept to avoid recomputing it).
    pub camera_to_world: DAffine3,
}

impl PinholeCamera {
    /// A camera from its image size, intrinsics and world → camera transform.
    pub fn new(width: u32, height: u32, intrinsics: Intrinsics, world_to_camera: DAffine3) -> Self {
        PinholeCamera {
            width,
            height,
            intrinsics,
            world_to_camera,
            camera_to_world: world_to_camera.inverse(),
        }
    }

    /// The camera of a validated rig-file entry.
    pub fn from_rig(camera: &rig_config::Camera) -> Self {
        let rotation = rotvec_to_mat3(camera.extrinsics.rotation_vector);
        let world_to_camera =
            DAffine3::from_mat3_translation(rotation, camera.extrinsics.translation);
        Self::new(
            camera.width,
            camera.height,
            camera.intrinsics,
            world_to_camera,
        )
    }

    /// The camera centre in world coordinates, metres.
    pub fn centre(&self) -> DVec3 {
        self.camera_to_world.translation
    }

    /// Projects a world point to pixels; `None` when it is not in front of the camera.
    pub fn project(&self, world: DVec3) -> Option<DVec2> {
        self.project_camera_point(self.world_to_camera.transform_point3(world))
    }

    /// Projects a point given in camera coordinates to pixels; `None` when z ≤ 0.
    pub fn project_camera_point(&self, p: DVec3) -> Option<DVec2> {
        self.intrinsics
            .project_camera_point(p)
            .map(|(u, v)| DVec2::new(u, v))
    }

    /// True when the pixel lies inside the image.
    pub fn contains_pixel(&self, pixel: DVec2) -> bool {
        pixel.x >= 0.0
            && pixel.y >= 0.0
            && pixel.x < self.width as f64
            && pixel.y < self.height as f64
    }

    /// Undistorted normalised coordinates (x/z, y/z) of a pixel, by Newton iteration on the
    /// distortion model (the last iterate when it does not converge, which a lens
    /// check-rig accepts does not do; [`try_pixel_to_normalized`](Self::try_pixel_to_normalized)
    /// says so).
    pub fn pixel_to_normalized(&self, pixel: DVec2) -> DVec2 {
        let k = &self.intrinsics;
        let target = DVec2::new((pixel.x - k.cx) / k.fx, (pixel.y - k.cy) / k.fy);
        undistort(&k.distortion, target).0
    }

    /// [`pixel_to_normalized`](Self::pixel_to_normalized), or `None` when the iteration did
    /// not converge: re-distorting its result misses the pixel by more than 10⁻⁶ px.
    pub fn try_pixel_to_normalized(&self, pixel: DVec2) -> Option<DVec2> {
        let k = &self.intrinsics;
        let target = DVec2::new((pixel.x - k.cx) / k.fx, (pixel.y - k.cy) / k.fy);
        let (p, residual) = undistort(&k.distortion, target);
        (residual * k.fx.max(k.fy) <= 1e-6).then_some(p)
    }

    /// The world ray through a pixel (its direction is unit length).
    pub fn unproject(&self, pixel: DVec2) -> Ray {
        let n = self.pixel_to_normalized(pixel);
        let dir_cam = DVec3::new(n.x, n.y, 1.0).normalize();
        Ray {
            origin: self.centre(),
            direction: self.camera_to_world.transform_vector3(dir_cam),
        }
    }
}

/// Inverts [`Distortion::apply`] for distorted normalised coordinates `target`: the point and
/// how far re-distorting it lands from `target` (normalised units; 0 when converged).
fn undistort(d: &Distortion, target: DVec2) -> (DVec2, f64) {
    if d.is_zero() {
        return (target, 0.0);
    }
    let mut p = target;
    let miss = |p: DVec2| {
        let (xd, yd) = d.apply(p.x, p.y);
        DVec2::new(xd, yd) - target
    };
    for _ in 0..UNDISTORT_MAX_STEPS {
        let residual = miss(p);
        if residual.length_squared() < 1e-28 {
            break;
        }
        let jac = match d.model {
            LensModel::Pinhole => distortion_jacobian(d, p),
            LensModel::Rational | LensModel::Fisheye => numeric_jacobian(d, p),
        };
        if jac.determinant().abs() < 1e-12 {
            break;
        }
        let step = jac.inverse() * residual;
        if !step.is_finite() {
            break;
        }
        p -= step;
    }
    let r = miss(p).length();
    (p, if r.is_finite() { r } else { f64::INFINITY })
}

/// ∂(xd, yd)/∂(x, y) of any model by central differences (Newton needs no more: the step's
/// accuracy does not limit the converged point's).
fn numeric_jacobian(d: &Distortion, p: DVec2) -> DMat2 {
    let h = 1e-7 * (1.0 + p.length());
    let column = |e: DVec2| {
        let (a, b) = (d.apply(p.x + e.x, p.y + e.y), d.apply(p.x - e.x, p.y - e.y));
        DVec2::new(a.0 - b.0, a.1 - b.1) / (2.0 * h)
    };
    DMat2::from_cols(column(DVec2::new(h, 0.0)), column(DVec2::new(0.0, h)))
}

/// ∂(xd, yd)/∂(x, y) of the Brown–Conrady model (columns: ∂/∂x, ∂/∂y).
fn distortion_jacobian(d: &Distortion, p: DVec2) -> DMat2 {
    let (x, y) = (p.x, p.y);
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
    let dradial_dr2 = d.k1 + 2.0 * d.k2 * r2 + 3.0 * d.k3 * r2 * r2;
    let (drx, dry) = (dradial_dr2 * 2.0 * x, dradial_dr2 * 2.0 * y);
    let dxd_dx = radial + x * drx + 2.0 * d.p1 * y + 6.0 * d.p2 * x;
    let dxd_dy = x * dry + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
    let dyd_dx = y * drx + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
    let dyd_dy = radial + y * dry + 6.0 * d.p1 * y + 2.0 * d.p2 * x;
    DMat2::from_cols(DVec2::new(dxd_dx, dyd_dx), DVec2::new(dxd_dy, dyd_dy))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> PinholeCamera {
        let intrinsics = Intrinsics {
            fx: 500.0,
            fy: 480.0,
            cx: 320.0,
            cy: 240.0,
            distortion: Distortion {
                k1: -0.2,
                k2: 0.05,
                p1: 0.001,
                p2: -0.002,
                k3: 0.0,
                ..Distortion::default()
            },
        };
        PinholeCamera::new(
            640,
            480,
            intrinsics,
            DAffine3::from_translation(DVec3::new(0.0, 0.0, 4.0)),
        )
    }

    #[test]
    fn principal_axis_projects_to_principal_point() {
        let cam = camera();
        let px = cam.project(DVec3::new(0.0, 0.0, 1.0)).unwrap();
        assert!(px.abs_diff_eq(DVec2::new(320.0, 240.0), 1e-12));
        assert!(cam.project(DVec3::new(0.0, 0.0, -5.0)).is_none());
    }

    #[test]
    fn unprojected_ray_passes_through_the_point() {
        let cam = camera();
        let p = DVec3::new(0.7, -0.4, 1.5);
        let px = cam.project(p).unwrap();
        let ray = cam.unproject(px);
        let to_p = p - ray.origin;
        assert!(to_p.cross(ray.direction).length() < 1e-9);
    }

    #[test]
    fn every_lens_model_unprojects_what_it_projects_over_the_whole_image() {
        let lenses = [
            Distortion {
                model: LensModel::Rational,
                k1: 0.8,
                k2: -0.3,
                p1: 0.001,
                p2: -0.0015,
                k3: 0.05,
                k4: 1.1,
                k5: -0.2,
                k6: 0.08,
            },
            Distortion {
                model: LensModel::Fisheye,
                k1: -0.02,
                k2: 0.01,
                k3: -0.004,
                k4: 0.001,
                ..Distortion::default()
            },
        ];
        for d in lenses {
            let mut cam = camera();
            cam.intrinsics.distortion = d;
            for i in 0..=16 {
                for j in 0..=12 {
                    let px = DVec2::new(i as f64 * 40.0, j as f64 * 40.0);
                    let ray = cam.unproject(px);
                    let back = cam.project(ray.origin + ray.direction * 3.0).unwrap();
                    assert!((back - px).length() < 1e-6, "{:?}: {px} -> {back}", d.model);
                }
            }
        }
    }

    #[test]
    fn undistortion_says_when_it_does_not_converge() {
        let mut cam = camera();
        // A rational lens whose image radius r / (1 + 4 r²) never exceeds 0.25 (125 px from
        // the centre; check-rig refuses it): pixels beyond have no undistorted point.
        cam.intrinsics.distortion = Distortion {
            model: LensModel::Rational,
            k4: 4.0,
            ..Distortion::default()
        };
        assert!(cam
            .try_pixel_to_normalized(DVec2::new(330.0, 250.0))
            .is_some());
        assert!(cam
            .try_pixel_to_normalized(DVec2::new(630.0, 470.0))
            .is_none());
        // A lens check-rig accepts converges everywhere.
        let good = camera();
        for i in 0..=16 {
            for j in 0..=12 {
                let px = DVec2::new(i as f64 * 40.0, j as f64 * 30.0);
                assert!(good.try_pixel_to_normalized(px).is_some(), "{px}");
            }
        }
    }

    #[test]
    fn distortion_jacobian_matches_finite_differences() {
        let d = camera().intrinsics.distortion;
        let p = DVec2::new(0.3, -0.2);
        let j = distortion_jacobian(&d, p);
        let h = 1e-7;
        let f = |q: DVec2| {
            let (a, b) = d.apply(q.x, q.y);
            DVec2::new(a, b)
        };
        let dx = (f(p + DVec2::new(h, 0.0)) - f(p - DVec2::new(h, 0.0))) / (2.0 * h);
        let dy = (f(p + DVec2::new(0.0, h)) - f(p - DVec2::new(0.0, h))) / (2.0 * h);
        assert!(j.x_axis.abs_diff_eq(dx, 1e-6) && j.y_axis.abs_diff_eq(dy, 1e-6));
    }
}
