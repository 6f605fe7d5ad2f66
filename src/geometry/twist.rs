//! se(3) twists ξ = (v, ω): hat, exp, log and the adjoint, in the seed's notation with the
//! angle θ folded into the twist (θξ). Closed forms switch to Taylor series near θ = 0 so that
//! nothing divides by zero; the rotation log goes through a quaternion so θ near π stays exact.

use super::rotation::{mat3_to_rotvec, rotvec_to_mat3};
use glam::{DAffine3, DMat3, DMat4, DVec3, DVec4};

/// Below this rotation angle (radians) the series expansions are used. The closed forms lose
/// digits to cancellation (θ − sin θ) well above 1e-4, so the switch is at 1e-2, where the
/// series below are exact to ~1e-17.
const SMALL_ANGLE: f64 = 1e-2;

/// A twist ξ = (v, ω) ∈ se(3), the angle folded in: `v` is the linear part (metres), `w` the
/// angular part (radians, its length is the rotation angle).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear part v, metres.
    pub v: DVec3,
    /// Angular part ω, radians.
    pub w: DVec3,
}

/// The skew-symmetric matrix ω̂ with ω̂ x = ω × x.
pub fn skew(w: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, w.z, -w.y),
        DVec3::new(-w.z, 0.0, w.x),
        DVec3::new(w.y, -w.x, 0.0),
    )
}

impl Twist {
    /// The zero twist (identity motion).
    pub const ZERO: Twist = Twist {
        v: DVec3::ZERO,
        w: DVec3::ZERO,
    };

    /// A twist from its linear and angular parts.
    pub fn new(v: DVec3, w: DVec3) -> Self {
        Twist { v, w }
    }

    /// The unit twist of a revolute joint with unit `axis` through `point`: ξ = (−ω × q, ω).
    pub fn revolute(axis: DVec3, point: DVec3) -> Self {
        Twist {
            v: -axis.cross(point),
            w: axis,
        }
    }

    /// The unit twist of a prismatic joint along unit `axis`: ξ = (axis, 0).
    pub fn prismatic(axis: DVec3) -> Self {
        Twist {
            v: axis,
            w: DVec3::ZERO,
        }
    }

    /// This twist times a scalar (θ ξ).
    pub fn scaled(self, s: f64) -> Self {
        Twist {
            v: self.v * s,
            w: self.w * s,
        }
    }

    /// The components as (v₁, v₂, v₃, ω₁, ω₂, ω₃).
    pub fn to_array(self) -> [f64; 6] {
        [self.v.x, self.v.y, self.v.z, self.w.x, self.w.y, self.w.z]
    }

    /// A twist from (v₁, v₂, v₃, ω₁, ω₂, ω₃).
    pub fn from_array(a: [f64; 6]) -> Self {
        Twist {
            v: DVec3::new(a[0], a[1], a[2]),
            w: DVec3::new(a[3], a[4], a[5]),
        }
    }

    /// True when every component is finite.
    pub fn is_finite(self) -> bool {
        self.v.is_finite() && self.w.is_finite()
    }

    /// The 4×4 matrix ξ̂ = [[ω̂, v], [0, 0]].
    pub fn hat(self) -> DMat4 {
        let r = skew(self.w);
        DMat4::from_cols(
            r.x_axis.extend(0.0),
            r.y_axis.extend(0.0),
            r.z_axis.extend(0.0),
            DVec4::new(self.v.x, self.v.y, self.v.z, 0.0),
        )
    }

    /// The inverse of [`Twist::hat`]: reads (v, ω) from a 4×4 se(3) matrix.
    pub fn vee(m: &DMat4) -> Self {
        Twist {
            v: m.w_axis.truncate(),
            w: DVec3::new(m.y_axis.z, m.z_axis.x, m.x_axis.y),
        }
    }

    /// exp(ξ̂): the rigid motion of this twist (Rodrigues for the rotation, t = V v).
    pub fn exp(self) -> DAffine3 {
        let rotation = rotvec_to_mat3(self.w);
        DAffine3::from_mat3_translation(rotation, left_jacobian(self.w) * self.v)
    }

    /// log(M): the twist whose exponential is `m` (rotation angle in [0, π]).
    pub fn log(m: &DAffine3) -> Self {
        let w = mat3_to_rotvec(m.matrix3);
        Twist {
            v: left_jacobian_inverse(w) * m.translation,
            w,
        }
    }

    /// The adjoint action Ad_M ξ: the same motion expressed after the change of frame `m`,
    /// so that M exp(ξ̂) M⁻¹ = exp((Ad_M ξ)^).
    pub fn transformed_by(self, m: &DAffine3) -> Self {
        let r = m.matrix3;
        let t = m.translation;
        let w = r * self.w;
        Twist {
            v: r * self.v + t.cross(w),
            w,
        }
    }
}

/// The 6×6 adjoint matrix of `m`, acting on (v, ω) columns: [[R, t̂R], [0, R]].
pub fn adjoint(m: &DAffine3) -> [[f64; 6]; 6] {
    let r = m.matrix3;
    let tr = skew(m.translation) * r;
    let mut out = [[0.0; 6]; 6];
    for row in 0..3 {
        for col in 0..3 {
            out[row][col] = r.col(col)[row];
            out[row][col + 3] = tr.col(col)[row];
            out[row + 3][col + 3] = r.col(col)[row];
        }
    }
    out
}

/// V(ω) = I + (1 − cos θ)/θ² ω̂ + (θ − sin θ)/θ³ ω̂², the map from v to the translation of exp.
fn left_jacobian(w: DVec3) -> DMat3 {
    let theta2 = w.length_squared();
    let theta = theta2.sqrt();
    let (b, c) = if theta < SMALL_ANGLE {
        (
            0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0,
            1.0 / 6.0 - theta2 / 120.0 + theta2 * theta2 / 5040.0,
        )
    } else {
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    let k = skew(w);
    DMat3::IDENTITY + k * b + k * k * c
}

/// V(ω)⁻¹ = I − ½ ω̂ + (1/θ²)(1 − θ sin θ / (2(1 − cos θ))) ω̂².
fn left_jacobian_inverse(w: DVec3) -> DMat3 {
    let theta2 = w.length_squared();
    let theta = theta2.sqrt();
    let d = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta2 / 720.0 + theta2 * theta2 / 30240.0
    } else {
        (1.0 - theta * theta.sin() / (2.0 * (1.0 - theta.cos()))) / theta2
    };
    let k = skew(w);
    DMat3::IDENTITY - k * 0.5 + k * k * d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &DAffine3, b: &DAffine3, tol: f64) -> bool {
        a.matrix3.abs_diff_eq(b.matrix3, tol) && a.translation.abs_diff_eq(b.translation, tol)
    }

    #[test]
    fn revolute_twist_rotates_about_its_point() {
        let xi = Twist::revolute(DVec3::Z, DVec3::new(1.0, 0.0, 0.0));
        let m = xi.scaled(std::f64::consts::FRAC_PI_2).exp();
        // The axis point stays put; a point 1 m along +x from it swings to +y.
        assert!(m
            .transform_point3(DVec3::new(1.0, 0.0, 0.0))
            .abs_diff_eq(DVec3::new(1.0, 0.0, 0.0), 1e-12));
        assert!(m
            .transform_point3(DVec3::new(2.0, 0.0, 0.0))
            .abs_diff_eq(DVec3::new(1.0, 1.0, 0.0), 1e-12));
    }

    #[test]
    fn exp_matches_seed_closed_form() {
        // Seed: translation = (I − exp(θω̂))(ω × v) + ω ωᵀ v θ for unit ω.
        let w = DVec3::new(1.0, 2.0, -0.5).normalize();
        let v = DVec3::new(0.3, -0.2, 0.9);
        let theta = 1.1;
        let m = Twist::new(v * theta, w * theta).exp();
        let r = m.matrix3;
        let expected = (DMat3::IDENTITY - r) * w.cross(v) + w * w.dot(v) * theta;
        assert!(m.translation.abs_diff_eq(expected, 1e-12));
    }

    #[test]
    fn pure_translation_logs_to_zero_rotation() {
        let m = DAffine3::from_translation(DVec3::new(0.5, -1.0, 2.0));
        let xi = Twist::log(&m);
        assert_eq!(xi.w, DVec3::ZERO);
        assert!(xi.v.abs_diff_eq(DVec3::new(0.5, -1.0, 2.0), 1e-15));
    }

    #[test]
    fn hat_and_vee_are_inverse_and_hat_matches_cross_product() {
        let xi = Twist::new(DVec3::new(1.0, 2.0, 3.0), DVec3::new(-0.1, 0.2, 0.3));
        assert_eq!(Twist::vee(&xi.hat()), xi);
        let x = DVec3::new(0.4, -0.7, 1.3);
        let by_hat = xi.hat() * x.extend(1.0);
        assert!(by_hat.truncate().abs_diff_eq(xi.w.cross(x) + xi.v, 1e-15));
    }

    #[test]
    fn adjoint_conjugates_the_exponential() {
        let xi = Twist::new(DVec3::new(0.1, 0.2, -0.3), DVec3::new(0.4, -0.2, 0.7));
        let g = Twist::new(DVec3::new(1.0, -2.0, 0.5), DVec3::new(-0.3, 0.8, 0.1)).exp();
        let lhs = g * xi.exp() * g.inverse();
        let rhs = xi.transformed_by(&g).exp();
        assert!(close(&lhs, &rhs, 1e-12));
        let ad = adjoint(&g);
        let a = xi.to_array();
        let mut out = [0.0; 6];
        for (row, o) in out.iter_mut().enumerate() {
            *o = (0..6).map(|c| ad[row][c] * a[c]).sum();
        }
        let by_matrix = Twist::from_array(out);
        let by_action = xi.transformed_by(&g);
        assert!(
            by_matrix.v.abs_diff_eq(by_action.v, 1e-12)
                && by_matrix.w.abs_diff_eq(by_action.w, 1e-12)
        );
    }
}
