//! Warnings about a valid rig whose calibration cannot be right: what `check-rig` prints after
//! `ok:` (the rig still loads). Thresholds are documented choices for rooms people move in.

use crate::schema::{Camera, Rig};
use glam::DVec3;

/// A capture volume side longer than this is in the wrong unit (millimetres?), metres.
pub const LARGEST_VOLUME_SIDE_M: f64 = 100.0;
/// A volume side shorter than this is in the wrong unit (metres read as km?), metres.
pub const SMALLEST_VOLUME_SIDE_M: f64 = 0.2;
/// A camera farther than this from the volume's centre is in the wrong unit, metres.
pub const FARTHEST_CAMERA_M: f64 = 200.0;

/// Every warning about `rig`, as `FIELD: MESSAGE` lines.
pub fn rig_warnings(rig: &Rig) -> Vec<String> {
    let mut out = Vec::new();
    let size = rig.volume.size();
    let longest = size.max_element();
    if longest > LARGEST_VOLUME_SIDE_M {
        out.push(format!(
            "volume: a capture volume {:.0} x {:.0} x {:.0} m: rig files are in metres, and this looks like millimetres (divide by 1000; import-calibration --unit mm for an anipose file)",
            size.x, size.y, size.z
        ));
    } else if size.min_element() < SMALLEST_VOLUME_SIDE_M {
        out.push(format!(
            "volume: a capture volume {:.3} x {:.3} x {:.3} m is smaller than a person: rig files are in metres",
            size.x, size.y, size.z
        ));
    }
    let centre = rig.volume.centre();
    for (i, cam) in rig.cameras.iter().enumerate() {
        let c = camera_centre(cam);
        let distance = (c - centre).length();
        if distance > FARTHEST_CAMERA_M {
            out.push(format!(
                "camera[{i}].extrinsics.translation: camera {:?} is {distance:.0} m from the capture volume: translations are metres (millimetres?)",
                cam.id
            ));
        }
        let corners = corners_seen(cam, rig.volume.min, rig.volume.max);
        if corners == 0 {
            out.push(format!(
                "camera[{i}].extrinsics: camera {:?} sees none of the capture volume's 8 corners (only its centre): is the volume or the camera where you think?",
                cam.id
            ));
        }
    }
    out
}

fn camera_centre(cam: &Camera) -> DVec3 {
    -(cam.extrinsics.rotation_matrix().transpose() * cam.extrinsics.translation)
}

/// How many of the box's 8 corners project into `cam`'s image.
fn corners_seen(cam: &Camera, lo: DVec3, hi: DVec3) -> usize {
    (0..8)
        .filter(|k| {
            let p = DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            cam.intrinsics
                .project_camera_point(cam.extrinsics.world_to_camera(p))
                .is_some_and(|(u, v)| {
                    (0.0..f64::from(cam.width)).contains(&u)
                        && (0.0..f64::from(cam.height)).contains(&v)
                })
        })
        .count()
}
