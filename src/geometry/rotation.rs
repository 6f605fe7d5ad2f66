//! Rotation helpers: rotation vectors (axis × angle, radians), quaternions, matrices and the
//! BVH Euler convention. Conversions go through unit quaternions, which stay well conditioned
//! at every angle including 0 and π.

use glam::{DMat3, DQuat, DVec3};

/// The rotation matrix of rotation vector `r` (axis × angle, radians).
pub fn rotvec_to_mat3(r: DVec3) -> DMat3 {
    DMat3::from_quat(rotvec_to_quat(r))
}

/// The unit quaternion of rotation vector `r`.
pub fn rotvec_to_quat(r: DVec3) -> DQuat {
    let angle = r.length();
    if angle < 1e-8 {
        // sin(θ/2)/θ ≈ 1/2 − θ²/48: avoids dividing by a vanishing angle.
        let half = r * (0.5 - angle * angle / 48.0);
        return DQuat::from_xyzw(half.x, half.y, half.z, 1.0).normalize();
    }
    DQuat::from_axis_angle(r / angle, angle)
}

/// The rotation vector of unit quaternion `q`, with angle in [0, π].
pub fn quat_to_rotvec(q: DQuat) -> DVec3 {
    let q = if q.length_squared() > 0.0 {
        q.normalize()
    } else {
        DQuat::IDENTITY
    };
    let q = if q.w < 0.0 { -q } else { q };
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        // angle ≈ 2s, axis v/s: the rotation vector ≈ 2v/w.
        return v * (2.0 / q.w);
    }
    v * (2.0 * s.atan2(q.w) / s)
}

/// The rotation vector of rotation matrix `m` (orthonormal), angle in [0, π].
pub fn mat3_to_rotvec(m: DMat3) -> DVec3 {
    quat_to_rotvec(DQuat::from_mat3(&m))
}

/// The BVH rotation R = Rz(z)·Ry(y)·Rx(x) (angles in radians, intrinsic z first).
pub fn euler_zyx_to_quat(z: f64, y: f64, x: f64) -> DQuat {
    DQuat::from_rotation_z(z) * DQuat::from_rotation_y(y) * DQuat::from_rotation_x(x)
}

/// The angles (z, y, x) in radians with R = Rz(z)·Ry(y)·Rx(x), y within [−π/2, π/2].
pub fn quat_to_euler_zyx(q: DQuat) -> (f64, f64, f64) {
    let m = DMat3::from_quat(q);
    // m = Rz Ry Rx: m[2][0] (row 2, col 0) = −sin y.
    let sy = (-m.x_axis.z).clamp(-1.0, 1.0);
    let y = sy.asin();
    if sy.abs() < 1.0 - 1e-12 {
        let z = m.x_axis.y.atan2(m.x_axis.x);
        let x = m.y_axis.z.atan2(m.z_axis.z);
        (z, y, x)
    } else {
        // Gimbal lock: only z ∓ x is determined; put it all in z.
        let z = (-m.y_axis.x).atan2(m.y_axis.y);
        (z, y, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip() {
        for &(z, y, x) in &[(0.3, -0.4, 1.2), (-2.0, 1.0, 0.1), (0.0, 0.0, 0.0)] {
            let q = euler_zyx_to_quat(z, y, x);
            let (z2, y2, x2) = quat_to_euler_zyx(q);
            assert!(
                euler_zyx_to_quat(z2, y2, x2).abs_diff_eq(q, 1e-12)
                    || euler_zyx_to_quat(z2, y2, x2).abs_diff_eq(-q, 1e-12)
            );
        }
    }

    #[test]
    fn rotvec_round_trip_at_pi_and_zero() {
        let r = DVec3::new(0.0, std::f64::consts::PI, 0.0);
        let back = quat_to_rotvec(rotvec_to_quat(r));
        assert!((back.length() - std::f64::consts::PI).abs() < 1e-9);
        assert!(back.cross(r).length() < 1e-9);
        let tiny = DVec3::new(1e-12, -2e-12, 0.0);
        assert!(quat_to_rotvec(rotvec_to_quat(tiny)).abs_diff_eq(tiny, 1e-20));
    }
}
