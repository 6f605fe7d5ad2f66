//! Plücker lines L = (n, m): unit direction n and moment m = o × n for any point o on the line.
//! A point X lies on L exactly when X × n − m = 0; the norm of that vector is X's distance to L,
//! which is the seed's point-to-line constraint.

use super::camera::Ray;
use glam::DVec3;

/// A 3D line in Plücker coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PluckerLine {
    /// Unit direction n.
    pub direction: DVec3,
    /// Moment m = o × n, metres.
    pub moment: DVec3,
}

impl PluckerLine {
    /// The line through `point` along `direction`; `None` for a zero or non-finite direction.
    pub fn from_point_direction(point: DVec3, direction: DVec3) -> Option<Self> {
        let n = direction.try_normalize()?;
        point.is_finite().then(|| PluckerLine {
            direction: n,
            moment: point.cross(n),
        })
    }

    /// The line of a camera ray.
    pub fn from_ray(ray: &Ray) -> Option<Self> {
        Self::from_point_direction(ray.origin, ray.direction)
    }

    /// The constraint vector X × n − m (zero when X is on the line; perpendicular to n).
    pub fn residual(&self, x: DVec3) -> DVec3 {
        x.cross(self.direction) - self.moment
    }

    /// Distance from `x` to the line, metres.
    pub fn distance(&self, x: DVec3) -> f64 {
        self.residual(x).length()
    }

    /// The point of the line closest to the origin (n × m).
    pub fn closest_point_to_origin(&self) -> DVec3 {
        self.direction.cross(self.moment)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_is_perpendicular_distance() {
        let l =
            PluckerLine::from_point_direction(DVec3::new(1.0, 2.0, 0.0), DVec3::Z * 3.0).unwrap();
        assert!((l.distance(DVec3::new(4.0, 6.0, 17.0)) - 5.0).abs() < 1e-12);
        assert!(l.distance(DVec3::new(1.0, 2.0, -8.0)) < 1e-12);
        assert!(l
            .closest_point_to_origin()
            .abs_diff_eq(DVec3::new(1.0, 2.0, 0.0), 1e-12));
        assert!(PluckerLine::from_point_direction(DVec3::ZERO, DVec3::ZERO).is_none());
    }
}
