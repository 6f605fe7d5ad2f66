//! C3D export with the `c3dio` crate: integer point data (the form every reader takes) in
//! millimetres, the scale chosen from the data (0.1 mm while every point is within 3.2 m of
//! the origin, coarser beyond), `POINT:LABELS` from the marker set, the frame rate in the
//! header, world frame y up (`POINT:X_SCREEN` `+X`, `Y_SCREEN` `+Y`). A frame set without a
//! pose has its points flagged invalid (the residual word negative), as C3D marks a marker
//! that was not seen; readers give them as NaN.

use super::markers::MarkerFrames;
use crate::Error;
use c3dio::{C3d, DataFormat, MarkerPoint};
use std::path::Path;

/// The finest scale used, millimetres per count.
const FINEST_SCALE_MM: f64 = 0.1;
/// Counts used of the 16-bit range (headroom for rounding).
const COUNTS: f64 = 32_000.0;

/// Writes `markers` as a C3D file at `path` (its name must end in `.c3d`).
pub fn write_c3d(path: &Path, markers: &MarkerFrames) -> Result<(), Error> {
    let bad = |what: String| Error::Unsupported(format!("{}: {what}", path.display()));
    let frames = markers.frames.len();
    if frames == 0 {
        return Err(bad(
            "no frame set was tracked: nothing to write to the C3D file".into(),
        ));
    }
    if frames > usize::from(u16::MAX) {
        return Err(bad(format!(
            "{frames} frame sets, but a C3D header counts at most 65535: record shorter runs, or use --record-trc"
        )));
    }
    if path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_lowercase)
        != Some("c3d".into())
    {
        return Err(bad("a C3D file's name must end in .c3d".into()));
    }
    let largest_mm = markers
        .frames
        .iter()
        .flatten()
        .flatten()
        .map(|p| 1000.0 * p.abs().max_element())
        .fold(0.0f64, f64::max);
    let scale = (largest_mm / COUNTS).max(FINEST_SCALE_MM);
    let points = markers.labels.len();
    let mut data = Vec::with_capacity(frames * points);
    for frame in &markers.frames {
        for k in 0..points {
            data.push(match frame.as_ref().and_then(|f| f.get(k)) {
                Some(p) => {
                    let mm = *p * 1000.0;
                    let mut m = MarkerPoint::new(mm.x as f32, mm.y as f32, mm.z as f32);
                    // A positive residual is a measured point (one count: the scale).
                    m.residual = scale as f32;
                    m
                }
                // Residual 0: written with the invalid flag.
                None => MarkerPoint::default(),
            });
        }
    }
    let mut c3d = C3d::new();
    for (group, description) in [
        ("POINT", "3-D point parameters"),
        ("ANALOG", "Analog data parameters"),
        ("FORCE_PLATFORM", "Force platform parameters"),
        ("EVENT", "Event parameters"),
        ("EVENT_CONTEXT", "Event context parameters"),
        ("MANUFACTURER", "Manufacturer information"),
        ("SEG", "Segment parameters"),
    ] {
        c3d.parameters.insert_group(group, description.into());
    }
    // What readers look for in POINT besides what c3dio writes from `points`.
    c3d.parameters.insert(
        "POINT",
        "RATE",
        c3dio::Parameter::float(markers.rate as f32),
    );
    c3d.parameters
        .insert("POINT", "SCALE", c3dio::Parameter::float(scale as f32));
    c3d.points.points = grid::Grid::from_vec(data, points);
    c3d.points.labels = markers.labels.clone();
    c3d.points.descriptions = markers
        .labels
        .iter()
        .map(|l| {
            if l.ends_with("_lat") || l.ends_with("_ant") {
                "virtual marker on the tracked body model".to_string()
            } else {
                "joint centre".to_string()
            }
        })
        .collect();
    c3d.points.units = ['m', 'm', ' ', ' '];
    c3d.points.x_screen = Some(['+', 'X']);
    c3d.points.y_screen = Some(['+', 'Y']);
    c3d.points.frame_rate = markers.rate as f32;
    c3d.points.scale_factor = scale as f32;
    c3d.points.first_frame = 1;
    c3d.points.last_frame = frames as u16;
    c3d.points.format = DataFormat::Integer;
    // c3dio indexes its groups by name while writing; every group it writes is inserted above.
    // Should a future version need another, its panic is turned into this error, not a crash.
    let written = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        c3d.write_path(path.to_path_buf()).map(|_| ())
    }));
    match written {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(bad(format!("cannot write the C3D file: {e:?}"))),
        Err(_) => Err(bad(
            "the C3D writer (c3dio) failed; use --record-trc instead".into(),
        )),
    }
}
