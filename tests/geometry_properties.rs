//! Property tests of the geometry module: se(3) exp/log, rotations near 0 and π, camera
//! projection with distortion, Plücker lines.

use glam::{DAffine3, DVec2, DVec3};
use proptest::prelude::*;
use rig_config::{Distortion, Intrinsics};
use rigtrack::geometry::rotation::{mat3_to_rotvec, rotvec_to_mat3};
use rigtrack::geometry::{PinholeCamera, PluckerLine, Twist};
use std::f64::consts::PI;

fn unit_vector() -> impl Strategy<Value = DVec3> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("non-degenerate", |(x, y, z)| x * x + y * y + z * z > 1e-3)
        .prop_map(|(x, y, z)| DVec3::new(x, y, z).normalize())
}

fn vec3(range: f64) -> impl Strategy<Value = DVec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

/// A rotation vector with angle in `angles`.
fn rotvec(angles: std::ops::Range<f64>) -> impl Strategy<Value = DVec3> {
    (unit_vector(), angles).prop_map(|(axis, angle)| axis * angle)
}

fn rigid(angles: std::ops::Range<f64>) -> impl Strategy<Value = DAffine3> {
    (rotvec(angles), vec3(10.0))
        .prop_map(|(r, t)| DAffine3::from_mat3_translation(rotvec_to_mat3(r), t))
}

fn affine_close(a: &DAffine3, b: &DAffine3, tol: f64) -> bool {
    a.matrix3.abs_diff_eq(b.matrix3, tol) && a.translation.abs_diff_eq(b.translation, tol)
}

fn twist_close(a: Twist, b: Twist, tol: f64) -> bool {
    a.v.abs_diff_eq(b.v, tol) && a.w.abs_diff_eq(b.w, tol)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn exp_of_log_is_identity(m in rigid(0.0..PI)) {
        let back = Twist::log(&m).exp();
        prop_assert!(affine_close(&back, &m, 1e-9), "{:?} vs {:?}", back, m);
    }

    #[test]
    fn log_of_exp_is_identity_below_pi(w in rotvec(0.0..PI - 1e-3), v in vec3(5.0)) {
        let xi = Twist::new(v, w);
        let back = Twist::log(&xi.exp());
        prop_assert!(twist_close(back, xi, 1e-7), "{:?} vs {:?}", back, xi);
    }

    #[test]
    fn no_nan_near_zero_angle(w in rotvec(0.0..1e-6), v in vec3(5.0)) {
        let xi = Twist::new(v, w);
        let m = xi.exp();
        prop_assert!(m.is_finite());
        let back = Twist::log(&m);
        prop_assert!(back.is_finite());
        prop_assert!(twist_close(back, xi, 1e-9));
    }

    #[test]
    fn no_nan_near_pi(w in rotvec(PI - 1e-6..PI), v in vec3(5.0)) {
        let m = Twist::new(v, w).exp();
        prop_assert!(m.is_finite());
        let back = Twist::log(&m);
        prop_assert!(back.is_finite());
        // Near π the axis sign is ambiguous; the motion must still be the same.
        prop_assert!(affine_close(&back.exp(), &m, 1e-7));
        prop_assert!(back.w.length() <= PI + 1e-9);
    }

    #[test]
    fn rotation_vector_round_trip(r in rotvec(0.0..PI - 1e-6)) {
        let back = mat3_to_rotvec(rotvec_to_mat3(r));
        prop_assert!(back.abs_diff_eq(r, 1e-8));
    }

    #[test]
    fn adjoint_is_conjugation(m in rigid(0.0..PI), w in rotvec(0.0..2.0), v in vec3(2.0)) {
        let xi = Twist::new(v, w);
        let lhs = m * xi.exp() * m.inverse();
        let rhs = xi.transformed_by(&m).exp();
        prop_assert!(affine_close(&lhs, &rhs, 1e-8));
    }

    #[test]
    fn project_of_unproject_is_the_pixel(
        fx in 500.0f64..900.0,
        aspect in 0.95f64..1.05,
        cx in 300.0f64..340.0,
        cy in 220.0f64..260.0,
        k1 in -0.15f64..0.1,
        k2 in -0.02f64..0.02,
        k3 in -0.005f64..0.005,
        p1 in -0.002f64..0.002,
        p2 in -0.002f64..0.002,
        pose in rigid(0.0..PI),
        u in 0.0f64..640.0,
        v in 0.0f64..480.0,
        depth in 0.5f64..20.0,
    ) {
        let intrinsics = Intrinsics { fx, fy: fx * aspect, cx, cy, distortion: Distortion { k1, k2, p1, p2, k3, ..Distortion::default() } };
        let cam = PinholeCamera::new(640, 480, intrinsics, pose);
        let ray = cam.unproject(DVec2::new(u, v));
        prop_assert!((ray.direction.length() - 1.0).abs() < 1e-12);
        let point = ray.origin + ray.direction * depth;
        let px = cam.project(point).expect("a point on the ray is in front of the camera");
        prop_assert!(px.distance(DVec2::new(u, v)) < 1e-3, "pixel ({}, {}) came back as {:?}", u, v, px);
    }

    #[test]
    fn plucker_distance_is_perpendicular_distance(o in vec3(5.0), d in unit_vector(), t in -5.0f64..5.0, off in vec3(3.0)) {
        let line = PluckerLine::from_point_direction(o, d * 2.5).unwrap();
        prop_assert!(line.distance(o + d * t) < 1e-9);
        let perpendicular = off - d * off.dot(d);
        let p = o + d * t + perpendicular;
        prop_assert!((line.distance(p) - perpendicular.length()).abs() < 1e-9);
        prop_assert!(line.residual(p).dot(d).abs() < 1e-9);
    }
}
