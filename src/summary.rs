//! A person-readable summary of a validated rig: cameras, where they stand, how much of the
//! capture volume each sees, and the body model the subject section produces.

use crate::body::{humanoid, BodyModel};
use crate::geometry::PinholeCamera;
use crate::Error;
use glam::DVec3;
use rig_config::{CameraSource, Rig};
use std::fmt::Write;

/// How much of the capture volume one camera sees.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCoverage {
    /// Camera id.
    pub id: String,
    /// Camera centre in world coordinates, metres.
    pub centre: DVec3,
    /// Distance from the camera centre to the volume centre, metres.
    pub distance_to_centre: f64,
    /// Fraction (0–1) of a 5×3×5 grid of points spanning the volume that project into the image.
    pub volume_fraction_seen: f64,
}

/// Grid resolution along x, y, z used to estimate coverage.
const GRID: [usize; 3] = [5, 3, 5];

/// Coverage of the capture volume by every camera of `rig`.
pub fn coverage(rig: &Rig) -> Vec<CameraCoverage> {
    let v = &rig.volume;
    rig.cameras
        .iter()
        .map(|c| {
            let cam = PinholeCamera::from_rig(c);
            let mut seen = 0usize;
            let mut total = 0usize;
            for ix in 0..GRID[0] {
                for iy in 0..GRID[1] {
                    for iz in 0..GRID[2] {
                        let f = DVec3::new(
                            ix as f64 / (GRID[0] - 1) as f64,
                            iy as f64 / (GRID[1] - 1) as f64,
                            iz as f64 / (GRID[2] - 1) as f64,
                        );
                        let p = v.min + (v.max - v.min) * f;
                        total += 1;
                        if cam.project(p).is_some_and(|px| cam.contains_pixel(px)) {
                            seen += 1;
                        }
                    }
                }
            }
            CameraCoverage {
                id: c.id.clone(),
                centre: cam.centre(),
                distance_to_centre: cam.centre().distance(v.centre()),
                volume_fraction_seen: seen as f64 / total as f64,
            }
        })
        .collect()
}

fn source_name(source: &CameraSource) -> String {
    match source {
        CameraSource::V4l2(p) => format!("v4l2:{}", p.display()),
        CameraSource::Sim => "sim".to_string(),
        CameraSource::Replay(p) => format!("replay:{}", p.display()),
    }
}

/// A multi-line summary of `rig` and of the body model built for its subject.
pub fn describe(rig: &Rig) -> Result<String, Error> {
    let body: BodyModel = humanoid(&rig.subject)?;
    let mut s = String::new();
    let v = &rig.volume;
    let size = v.size();
    // Writing into a String cannot fail; the results are ignored deliberately.
    let _ = writeln!(s, "rig {:?}: {}", rig.name, rig.description);
    let _ = writeln!(
        s,
        "capture volume: {:.1} x {:.1} x {:.1} m, centre ({:.2}, {:.2}, {:.2})",
        size.x,
        size.y,
        size.z,
        v.centre().x,
        v.centre().y,
        v.centre().z
    );
    let _ = writeln!(s, "cameras: {}", rig.cameras.len());
    for (c, cov) in rig.cameras.iter().zip(coverage(rig)) {
        let _ = writeln!(
            s,
            "  {:<6} {:<18} {}x{} {} @ {} fps, f = {:.0} px, at ({:.2}, {:.2}, {:.2}) m, {:.2} m from centre, sees {:.0}% of the volume",
            c.id,
            source_name(&c.source),
            c.width,
            c.height,
            c.pixel_format.name(),
            c.fps,
            c.intrinsics.fx,
            cov.centre.x,
            cov.centre.y,
            cov.centre.z,
            cov.distance_to_centre,
            cov.volume_fraction_seen * 100.0
        );
    }
    let _ = writeln!(
        s,
        "sync: frames within {} us form a set; a set missing more than {} camera(s) counts as dropped",
        rig.sync.tolerance_us, rig.sync.max_missing
    );
    let _ = writeln!(
        s,
        "subject: {:.2} m tall -> body model with {} joints, {} DoF, {} shapes (thigh {:.3} m, shank {:.3} m, upper arm {:.3} m, forearm {:.3} m)",
        rig.subject.height,
        body.skeleton.joints().len(),
        body.skeleton.dof_count(),
        body.shapes.len(),
        body.segment_length(crate::body::BodyPart::Thigh),
        body.segment_length(crate::body::BodyPart::Shank),
        body.segment_length(crate::body::BodyPart::UpperArm),
        body.segment_length(crate::body::BodyPart::Forearm),
    );
    let _ = writeln!(
        s,
        "tracker: at most {} ICP iterations per frame set, at least {} views",
        rig.tracker.max_iterations, rig.tracker.min_views
    );
    if rig
        .cameras
        .iter()
        .any(|c| c.source == rig_config::CameraSource::Sim)
    {
        let _ = writeln!(
            s,
            "simulated subject: {}",
            simulated_subject(&rig.sim.subject)
        );
    }
    Ok(s)
}

/// The simulated subject's model and build, for people.
pub fn simulated_subject(subject: &rig_config::SimSubject) -> String {
    match subject.model {
        rig_config::SubjectModel::Primitives => {
            "primitives (the tracker's own shapes, perturbed by sim.length_perturbation and sim.radius_perturbation)".into()
        }
        rig_config::SubjectModel::Mesh if subject.build.is_empty() => {
            "mesh (the MakeHuman body, CC0), base build".into()
        }
        rig_config::SubjectModel::Mesh => {
            let build: Vec<String> = subject
                .build
                .iter()
                .map(|(name, w)| format!("{name} {w:.2}"))
                .collect();
            format!("mesh (the MakeHuman body, CC0), build {}", build.join(", "))
        }
    }
}
