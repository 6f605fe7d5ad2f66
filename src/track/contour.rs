//! Model contour points: the occluding contours of the body shapes seen from one camera
//! (sphere outlines, capsule rims and cap outlines, box silhouette edges), sampled about every
//! [`CONTOUR_SPACING_PX`] pixels. A point is kept where it lies on the model's own silhouette,
//! and kept as *interior* where it is seen in front of another part (an arm across the chest:
//! its outline is an edge inside the silhouette, not on it). It is dropped when the ray through
//! it passes inside a shape in front of it, or inside its own capsule's body (a cap point).
//! Each point keeps its 3D position and the joint that carries it, for the point-to-line
//! constraints.

use crate::body::{PlacedShape, ShapeKind};
use crate::geometry::PinholeCamera;
use glam::{DMat3, DVec2, DVec3};

/// Target spacing of contour samples along the image outline, pixels.
pub const CONTOUR_SPACING_PX: f64 = 5.0;

/// Most contour points kept per view (the default body at 5 m makes about 200).
pub const MAX_CONTOUR_POINTS: usize = 768;

/// How far inside a shape a ray must pass to hide a contour point, pixels.
const HIDE_MARGIN_PX: f64 = 1.0;

/// How far behind a contour point another part must begin for the point to count as interior,
/// metres (nearer, it is hidden as before): where two parts meet (the forearm's rim at the
/// elbow, over the upper arm) the surface runs on without an edge the image could show.
const INTERIOR_GAP_M: f64 = 0.03;

/// One model contour point in one view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContourPoint {
    /// World position on the shape's rim, metres.
    pub world: DVec3,
    /// Its projection, pixels.
    pub pixel: DVec2,
    /// Outward unit normal of the silhouette outline in the image.
    pub normal: DVec2,
    /// The joint whose frame carries the shape.
    pub joint: usize,
    /// Index of the shape in the placed shape list it came from.
    pub shape: usize,
    /// Outward unit normal of the shape's surface at `world` (the direction a growing radius
    /// moves the point).
    pub outward: DVec3,
    /// Seen in front of another part of the body: the outline lies inside the model's
    /// silhouette, where the image shows it as a colour edge if at all.
    pub interior: bool,
}

/// Writes the visible occluding-contour points of `shapes` seen by `camera` into `out`
/// (cleared first; at most [`MAX_CONTOUR_POINTS`], capacity reserved by the caller).
pub fn model_contour(camera: &PinholeCamera, shapes: &[PlacedShape], out: &mut Vec<ContourPoint>) {
    out.clear();
    let o = camera.centre();
    let f = camera.intrinsics.fx.max(camera.intrinsics.fy);
    // Screen circles that bound each shape: a point outside a shape's circle cannot be hidden
    // by it, which spares most exact tests.
    let mut bounds = [(DVec2::ZERO, f64::INFINITY); crate::body::raster::MAX_SHAPES];
    for (b, s) in bounds.iter_mut().zip(shapes) {
        *b = screen_bound(camera, o, f, s);
    }
    let bounds = &bounds[..shapes.len().min(crate::body::raster::MAX_SHAPES)];
    let push =
        |world: DVec3, outward: DVec3, joint: usize, shape: usize, out: &mut Vec<ContourPoint>| {
            if out.len() >= MAX_CONTOUR_POINTS {
                return;
            }
            let Some(pixel) = camera.project(world) else {
                return;
            };
            if !camera.contains_pixel(pixel) {
                return;
            }
            // The image normal: where a small outward step lands.
            let depth = (world - o).length();
            let Some(step) = camera.project(world + outward * (depth / f)) else {
                return;
            };
            let Some(normal) = (step - pixel).try_normalize() else {
                return;
            };
            let interior = match visibility(o, world, pixel, shape, shapes, bounds, f) {
                Visibility::Hidden => return,
                Visibility::Outline => false,
                Visibility::Interior => true,
            };
            out.push(ContourPoint {
                world,
                pixel,
                normal,
                joint,
                shape,
                outward,
                interior,
            });
        };
    for (k, s) in shapes.iter().enumerate() {
        match s.kind {
            ShapeKind::Sphere { centre, radius } => {
                sphere_rim(o, centre, radius, f, |x, n| push(x, n, s.joint, k, out));
            }
            ShapeKind::Capsule { a, b, radius } => {
                sphere_rim(o, a, radius, f, |x, n| push(x, n, s.joint, k, out));
                sphere_rim(o, b, radius, f, |x, n| push(x, n, s.joint, k, out));
                cylinder_rims(camera, o, a, b, radius, |x, n| push(x, n, s.joint, k, out));
            }
            ShapeKind::Box {
                centre,
                half_extents,
            } => box_edges(camera, o, centre, s.rotation, half_extents, |x, n| {
                push(x, n, s.joint, k, out)
            }),
        }
    }
}

/// A unit vector perpendicular to unit `d`.
fn perpendicular(d: DVec3) -> DVec3 {
    let helper = if d.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    d.cross(helper).normalize()
}

/// The outline of a sphere seen from `o`: the circle of tangency, with outward directions.
fn sphere_rim(o: DVec3, c: DVec3, r: f64, f: f64, mut emit: impl FnMut(DVec3, DVec3)) {
    let d = c - o;
    let l2 = d.length_squared();
    if l2 <= r * r * 1.0201 || r <= 0.0 {
        return;
    }
    let l = l2.sqrt();
    let centre = c - d * (r * r / l2);
    let rho = r * (1.0 - r * r / l2).sqrt();
    let u = perpendicular(d / l);
    let v = (d / l).cross(u);
    let perimeter_px = std::f64::consts::TAU * rho * f / l;
    let k = (perimeter_px / CONTOUR_SPACING_PX).ceil().clamp(6.0, 64.0) as usize;
    for i in 0..k {
        let a = std::f64::consts::TAU * i as f64 / k as f64;
        let e = u * a.cos() + v * a.sin();
        emit(centre + e * rho, e);
    }
}

/// The two rim lines of a capsule's cylinder seen from `o`.
fn cylinder_rims(
    camera: &PinholeCamera,
    o: DVec3,
    a: DVec3,
    b: DVec3,
    r: f64,
    mut emit: impl FnMut(DVec3, DVec3),
) {
    let ab = b - a;
    let Some(u) = ab.try_normalize() else {
        return;
    };
    let length_px = match (camera.project(a), camera.project(b)) {
        (Some(pa), Some(pb)) => (pb - pa).length(),
        _ => return,
    };
    let k = (length_px / CONTOUR_SPACING_PX).ceil().clamp(1.0, 64.0) as usize;
    for i in 0..=k {
        let p = a + ab * (i as f64 / k as f64);
        let w = p - o;
        let w_perp = w - u * w.dot(u);
        let dist = w_perp.length();
        if dist <= r * 1.01 {
            continue;
        }
        let wh = w_perp / dist;
        let alpha = -r / dist;
        let beta = (1.0 - alpha * alpha).sqrt();
        let side = u.cross(wh);
        for sign in [-1.0, 1.0] {
            let n = wh * alpha + side * (sign * beta);
            emit(p + n * r, n);
        }
    }
}

/// The silhouette edges of a box (edges between a face turned to the camera and one turned
/// away), sampled, with outward directions.
fn box_edges(
    camera: &PinholeCamera,
    o: DVec3,
    centre: DVec3,
    rotation: DMat3,
    h: DVec3,
    mut emit: impl FnMut(DVec3, DVec3),
) {
    let axes = [rotation.x_axis, rotation.y_axis, rotation.z_axis];
    let half = [h.x, h.y, h.z];
    // facing[axis][side]: is the face at sign (side 0: −, 1: +) along axis turned to the camera?
    let mut facing = [[false; 2]; 3];
    for k in 0..3 {
        for (side, sign) in [-1.0f64, 1.0].into_iter().enumerate() {
            let n = axes[k] * sign;
            let face = centre + n * half[k];
            facing[k][side] = n.dot(face - o) < 0.0;
        }
    }
    for a in 0..3 {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        for (sb_i, sb) in [-1.0f64, 1.0].into_iter().enumerate() {
            for (sc_i, sc) in [-1.0f64, 1.0].into_iter().enumerate() {
                if facing[b][sb_i] == facing[c][sc_i] {
                    continue;
                }
                let mid = centre + axes[b] * (sb * half[b]) + axes[c] * (sc * half[c]);
                let start = mid - axes[a] * half[a];
                let end = mid + axes[a] * half[a];
                let outward = (axes[b] * sb + axes[c] * sc).normalize();
                let length_px = match (camera.project(start), camera.project(end)) {
                    (Some(p), Some(q)) => (q - p).length(),
                    _ => continue,
                };
                let k = (length_px / CONTOUR_SPACING_PX).ceil().clamp(1.0, 32.0) as usize;
                for i in 0..=k {
                    emit(start + (end - start) * (i as f64 / k as f64), outward);
                }
            }
        }
    }
}

/// A screen circle (centre, radius in pixels) containing the projection of `s`; an infinite
/// radius when the shape is too close to the camera to bound.
fn screen_bound(camera: &PinholeCamera, o: DVec3, f: f64, s: &PlacedShape) -> (DVec2, f64) {
    let (c, r) = match s.kind {
        ShapeKind::Sphere { centre, radius } => (centre, radius),
        ShapeKind::Capsule { a, b, radius } => ((a + b) * 0.5, (a - b).length() * 0.5 + radius),
        ShapeKind::Box {
            centre,
            half_extents,
        } => (centre, half_extents.length()),
    };
    let depth = (c - o).length();
    match camera.project(c) {
        Some(p) if depth > 2.0 * r && camera.intrinsics.distortion.is_zero() => {
            // The bounding sphere's image is within f·r/(depth − r) of the projected centre.
            (p, f * r / (depth - r) * 1.05 + 2.0)
        }
        _ => (DVec2::ZERO, f64::INFINITY),
    }
}

/// How a contour point is seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Visibility {
    /// On the model's silhouette outline.
    Outline,
    /// Seen, in front of another part of the body.
    Interior,
    /// Behind another part, or inside its own shape's outline.
    Hidden,
}

/// How the point `x` of shape `own` (seen from `o` at `pixel`) is seen: hidden when the ray
/// passes more than [`HIDE_MARGIN_PX`] inside its own shape or inside another whose surface
/// along the ray begins in front of `x` (or less than [`INTERIOR_GAP_M`] behind it); interior
/// when it passes inside others only farther behind.
fn visibility(
    o: DVec3,
    x: DVec3,
    pixel: DVec2,
    own: usize,
    shapes: &[PlacedShape],
    bounds: &[(DVec2, f64)],
    f: f64,
) -> Visibility {
    let Some(d) = (x - o).try_normalize() else {
        return Visibility::Hidden;
    };
    let depth = (x - o).dot(d);
    let mut seen = Visibility::Outline;
    for (k, (s, &(c, r))) in shapes.iter().zip(bounds).enumerate() {
        if r.is_finite() && (pixel - c).length_squared() > r * r {
            continue;
        }
        // The margin in metres at the shape's depth.
        let margin = |p: DVec3| HIDE_MARGIN_PX * (p - o).dot(d).max(0.1) / f;
        // Where the ray enters the shape (a distance along it), when it passes inside.
        let entry = match s.kind {
            ShapeKind::Sphere { centre, radius } => {
                let t = (centre - o).dot(d);
                let dist2 = (centre - o - d * t).length_squared();
                let r = radius - margin(centre);
                (t > 0.0 && r > 0.0 && dist2 < r * r).then(|| t - (r * r - dist2).sqrt())
            }
            ShapeKind::Capsule { a, b, radius } => {
                let (dist, mid) = line_segment_distance(o, d, a, b);
                let r = radius - margin(mid);
                // The front of the capsule's surface at its closest approach to the ray.
                (r > 0.0 && dist < r).then(|| (mid - o).dot(d) - (r * r - dist * dist).sqrt())
            }
            ShapeKind::Box {
                centre,
                half_extents,
            } => {
                let m = margin(centre);
                let shrunk = half_extents - DVec3::splat(m);
                if shrunk.min_element() <= 0.0 {
                    continue;
                }
                let rt = s.rotation.transpose();
                ray_box_entry(rt * (o - centre), rt * d, shrunk)
            }
        };
        let Some(entry) = entry else {
            continue;
        };
        if k == own || entry < depth + INTERIOR_GAP_M {
            return Visibility::Hidden;
        }
        seen = Visibility::Interior;
    }
    seen
}

/// Distance between the line o + t·d (d unit, any t) and the segment a–b, and the segment's
/// closest point.
fn line_segment_distance(o: DVec3, d: DVec3, a: DVec3, b: DVec3) -> (f64, DVec3) {
    let ab = b - a;
    let w0 = a - o;
    let aa = ab.dot(ab);
    let bd = ab.dot(d);
    let den = aa - bd * bd;
    let s = if den > 1e-12 {
        ((bd * d.dot(w0) - w0.dot(ab)) / den).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let p = a + ab * s;
    let t = (p - o).dot(d);
    ((p - (o + d * t)).length(), p)
}

/// Where the ray o + t·d (t > 0) enters the box |x| ≤ h in its own frame (0 when it starts
/// inside), or `None` when it misses.
fn ray_box_entry(o: DVec3, d: DVec3, h: DVec3) -> Option<f64> {
    let (mut near, mut far) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k].abs() > h[k] {
                return None;
            }
            continue;
        }
        let (t1, t2) = ((-h[k] - o[k]) / d[k], (h[k] - o[k]) / d[k]);
        near = near.max(t1.min(t2));
        far = far.min(t1.max(t2));
    }
    (near < far).then_some(near)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::raster::ShapeRaster;
    use crate::body::{humanoid, Pose};

    #[test]
    fn contour_points_lie_on_the_silhouette_outline() {
        let rig = rig_config::default_rig().unwrap();
        let body = humanoid(&rig.subject).unwrap();
        let mut pose = Pose::zero(&body.skeleton);
        pose.set_root_translation(DVec3::new(0.1, body.standing_root_height(), -0.2));
        pose.set_root_rotation(DVec3::new(0.0, 0.7, 0.0));
        let mut shapes = Vec::new();
        body.place_shapes(&pose, &mut shapes);
        let camera = PinholeCamera::from_rig(&rig.cameras[0]);
        let mut mask = vec![0u8; 640 * 480];
        ShapeRaster::new(&camera).silhouette(&shapes, &mut mask);
        let mut all = Vec::with_capacity(MAX_CONTOUR_POINTS);
        model_contour(&camera, &shapes, &mut all);
        // Interior points (parts seen in front of others) lie inside the silhouette.
        let (interior, points): (Vec<ContourPoint>, Vec<ContourPoint>) =
            all.iter().partition(|c| c.interior);
        assert!(points.len() > 100, "{} points", points.len());
        let at = |p: DVec2| {
            let (x, y) = (p.x.floor() as usize, p.y.floor() as usize);
            mask[y.min(479) * 640 + x.min(639)] != 0
        };
        // Two pixels outward is outside the silhouette and two inward inside, for nearly all
        // (the rest sit in the corners where two outlines meet, or on the thin feet). Without
        // the visibility test only 57 % pass.
        let good = points
            .iter()
            .filter(|c| !at(c.pixel + c.normal * 2.0) && at(c.pixel - c.normal * 2.0))
            .count();
        assert!(
            good as f64 >= 0.88 * points.len() as f64,
            "{good} of {} points sit on the outline",
            points.len()
        );
        // And the outline is covered: most outline pixels have a contour point within the spacing.
        let mut outline = 0;
        let mut covered = 0;
        for y in 1..479 {
            for x in 1..639 {
                let i = y * 640 + x;
                if mask[i] != 0
                    && (mask[i - 1] == 0
                        || mask[i + 1] == 0
                        || mask[i - 640] == 0
                        || mask[i + 640] == 0)
                {
                    outline += 1;
                    let p = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                    if points
                        .iter()
                        .any(|c| (c.pixel - p).length() < CONTOUR_SPACING_PX)
                    {
                        covered += 1;
                    }
                }
            }
        }
        assert!(
            covered as f64 > 0.9 * outline as f64,
            "{covered} of {outline}"
        );
        let inside = interior.iter().filter(|c| at(c.pixel)).count();
        assert!(
            inside as f64 >= 0.95 * interior.len() as f64,
            "{inside} of {} interior points inside the silhouette",
            interior.len()
        );
    }

    /// An arm (a thin capsule) in front of the torso (a thick one) from the camera: its rims
    /// are interior contour points, the torso's outline is not; behind the torso, the arm's
    /// rims are hidden where the torso covers them.
    #[test]
    fn a_limb_in_front_of_the_body_gives_interior_points_and_behind_it_none() {
        use crate::body::BodyPart;
        let rig = rig_config::default_rig().unwrap();
        let camera = PinholeCamera::from_rig(&rig.cameras[0]);
        let o = camera.centre();
        let centre = DVec3::new(0.0, 1.0, 0.0);
        let towards = DVec3::new(o.x - centre.x, 0.0, o.z - centre.z).normalize();
        let capsule = |mid: DVec3, half: f64, radius: f64, joint: usize| PlacedShape {
            part: BodyPart::Torso,
            joint,
            kind: ShapeKind::Capsule {
                a: mid - DVec3::Y * half,
                b: mid + DVec3::Y * half,
                radius,
            },
            rotation: DMat3::IDENTITY,
        };
        let torso = capsule(centre, 0.25, 0.15, 0);
        let mut points = Vec::with_capacity(MAX_CONTOUR_POINTS);
        for (side, expect_interior) in [(1.0, true), (-1.0, false)] {
            let arm = capsule(centre + towards * (side * 0.3), 0.15, 0.04, 1);
            model_contour(&camera, &[torso, arm], &mut points);
            let (arm_interior, arm_outline) =
                points
                    .iter()
                    .filter(|p| p.shape == 1)
                    .fold(
                        (0, 0),
                        |(i, n), p| if p.interior { (i + 1, n) } else { (i, n + 1) },
                    );
            let torso_interior = points.iter().filter(|p| p.shape == 0 && p.interior).count();
            if expect_interior {
                assert!(
                    arm_interior > 10 && arm_outline == 0,
                    "{arm_interior} / {arm_outline}"
                );
            } else {
                assert!(
                    arm_interior == 0 && arm_outline == 0,
                    "{arm_interior} / {arm_outline}"
                );
            }
            // The torso is on the outline, where the arm does not cover it, in both cases.
            assert_eq!(torso_interior, 0);
            assert!(points.iter().filter(|p| p.shape == 0).count() > 20);
        }
    }
}
