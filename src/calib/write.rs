//! Imported cameras as a rig file: the template's settings (or commented defaults and an
//! estimated capture volume) and one `[[camera]]` table per camera.

use super::ImportedCamera;
use crate::geometry::rotation::mat3_to_rotvec;
use glam::{DMat3, DVec3};
use rig_config::LensModel;
use std::fmt::Write as _;

/// Where the rest of the rig file comes from.
pub enum RigTemplate<'a> {
    /// A rig file's text: everything but its `[[camera]]` tables is kept.
    File(&'a str),
    /// No template: defaults, and a capture volume every camera sees.
    Defaults,
}

/// The rotation that turns a z-up world (Qualisys, Vicon) into rigtrack's y-up one: −90°
/// about x, (x, y, z) ↦ (x, z, −y).
pub fn z_up_to_y_up() -> DMat3 {
    DMat3::from_rotation_x(-std::f64::consts::FRAC_PI_2)
}

/// `cameras` with the world turned by `q` (world_new = q · world_old).
pub fn turn_world(cameras: &mut [ImportedCamera], q: DMat3) {
    for c in cameras {
        c.rotation *= q.transpose();
    }
}

/// The capture volume estimated from the cameras alone: centred on the point nearest every
/// camera's optical axis (least squares), a cube of side 60 % of the nearest camera's distance
/// from it (1–10 m). `None` when the axes are all parallel.
pub fn estimate_volume(cameras: &[ImportedCamera]) -> Option<(DVec3, DVec3)> {
    let mut a = DMat3::ZERO;
    let mut b = DVec3::ZERO;
    for c in cameras {
        let d = c.rotation.transpose() * DVec3::Z;
        let m = DMat3::IDENTITY - DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        a += m;
        b += m * c.centre();
    }
    if a.determinant().abs() < 1e-9 {
        return None;
    }
    let p = a.inverse() * b;
    let nearest = cameras
        .iter()
        .map(|c| (c.centre() - p).length())
        .fold(f64::INFINITY, f64::min);
    let half = (0.6 * nearest).clamp(1.0, 10.0) * 0.5;
    Some((p - DVec3::splat(half), p + DVec3::splat(half)))
}

/// The rig file for `cameras` (their ids, in order; devices `/dev/video0`, ... to edit).
pub fn rig_text(cameras: &[ImportedCamera], template: &RigTemplate<'_>, source: &str) -> String {
    let mut s = format!("# Written by `rigtrack import-calibration` from {source}.\n# Check it: rigtrack check-rig FILE, and rigtrack project --rig FILE X Y Z with a known point.\n\n");
    match template {
        RigTemplate::File(text) => {
            let mut table: toml::Table = text.parse().unwrap_or_default();
            table.remove("camera");
            s += &toml::to_string(&table).unwrap_or_default();
            s += "\n";
        }
        RigTemplate::Defaults => {
            s += "[rig]\nname = \"imported\"\n\n";
            match estimate_volume(cameras) {
                Some((lo, hi)) => {
                    let _ = write!(
                        s,
                        "# Estimated: centred where the cameras' optical axes pass closest, a cube of 60 % of the\n# nearest camera's distance. Set it to the space the subject moves in.\n[volume]\nmin = [{:.3}, {:.3}, {:.3}]\nmax = [{:.3}, {:.3}, {:.3}]\n\n",
                        lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
                    );
                }
                None => s += "# The cameras' axes are parallel: set the capture volume by hand.\n[volume]\nmin = [-2.5, 0.0, -2.5]\nmax = [2.5, 2.0, 2.5]\n\n",
            }
            s += "[sync]\ntolerance_us = 2000   # frames of one set are at most this far apart\nmax_missing = 1\n\n[subject]\nheight = 1.70         # the subject's height, metres\n\n";
        }
    }
    for (i, c) in cameras.iter().enumerate() {
        let [fx, fy, cx, cy] = c.focal;
        let d = &c.distortion;
        let coefficients: Vec<(&str, f64)> = match d.model {
            LensModel::Pinhole => vec![
                ("k1", d.k1),
                ("k2", d.k2),
                ("p1", d.p1),
                ("p2", d.p2),
                ("k3", d.k3),
            ],
            LensModel::Rational => vec![
                ("k1", d.k1),
                ("k2", d.k2),
                ("p1", d.p1),
                ("p2", d.p2),
                ("k3", d.k3),
                ("k4", d.k4),
                ("k5", d.k5),
                ("k6", d.k6),
            ],
            LensModel::Fisheye => vec![("k1", d.k1), ("k2", d.k2), ("k3", d.k3), ("k4", d.k4)],
        };
        let r = mat3_to_rotvec(c.rotation);
        let t = c.translation;
        let _ = write!(
            s,
            "[[camera]]\nid = {:?}\nsource = \"v4l2:/dev/video{i}\"   # the device of this camera\nwidth = {}\nheight = {}\nfps = 60\npixel_format = \"YUYV\"\n\n[camera.intrinsics]\nmodel = \"{}\"\nfx = {fx:?}\nfy = {fy:?}\ncx = {cx:?}\ncy = {cy:?}\n",
            c.name,
            c.size.0,
            c.size.1,
            d.model.name()
        );
        for (name, value) in coefficients {
            let _ = writeln!(s, "{name} = {value:?}");
        }
        let _ = write!(
            s,
            "\n[camera.extrinsics]\nrotation = [{:?}, {:?}, {:?}]\ntranslation = [{:?}, {:?}, {:?}]\n\n",
            r.x, r.y, r.z, t.x, t.y, t.z
        );
    }
    s
}
