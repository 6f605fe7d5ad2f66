//! Qualisys QTM's calibration export (`.qca.txt`, XML), with the conventions of Pose2Sim's
//! converter (`calib_qca_to_toml`): each `cameras/camera` (named by its `serial`) has
//! `fov_video` (`left`, `right`, `top`, `bottom`: the image is right − left by bottom − top),
//! `intrinsic` in sub-pixel units of 1/64 px (`focalLengthU/V`, `centerPointU/V`, the centre
//! then taken relative to the video window's corner; `radialDistortion1/2` and
//! `tangentalDistortion1/2` likewise over 64) and `transform`: the camera's position `x y z`
//! in mm and its orientation `r11 … r33`, whose rows turn world into camera coordinates of a
//! camera looking down its −z axis with y up (so rigtrack's camera is that one turned half
//! round about x). QTM's world is z up: `--up z` turns it into rigtrack's y up.

use super::{read, rotation_from_rows, CalibError, ImportedCamera};
use glam::{DMat3, DVec3};
use quick_xml::events::Event;
use rig_config::Distortion;
use std::collections::BTreeMap;
use std::path::Path;

/// One element's attributes, by name.
type Attributes = BTreeMap<String, String>;
/// A camera's serial and its `fov_video`, `intrinsic` and `transform` elements' attributes.
type CameraElements = (String, BTreeMap<String, Attributes>);

/// Sub-pixel units per pixel of QTM's `intrinsic` values.
const SUBPIXELS: f64 = 64.0;

/// The cameras of one `.qca.txt` file, in the file's order.
pub fn read_file(path: &Path) -> Result<Vec<ImportedCamera>, CalibError> {
    let text = read(path)?;
    let mut reader = quick_xml::Reader::from_str(&text);
    let mut cameras: Vec<CameraElements> = Vec::new();
    let mut inside_camera = false;
    loop {
        let event = reader.read_event().map_err(|e| {
            let line = text[..(reader.buffer_position() as usize).min(text.len())]
                .lines()
                .count()
                .max(1);
            CalibError::format(path, format!("line {line}"), format!("not valid XML: {e}"))
        })?;
        let (element, closes) = match &event {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            Event::End(e) => {
                if e.name().as_ref() == "camera" {
                    inside_camera = false;
                }
                (None, false)
            }
            Event::Eof => break,
            _ => (None, false),
        };
        let Some(e) = element else { continue };
        let name = e.name().as_ref().to_string();
        let mut attrs = BTreeMap::new();
        for a in e.attributes().flatten() {
            let value = a
                .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                .map(|v| v.into_owned())
                .unwrap_or_default();
            attrs.insert(a.key.as_ref().to_string(), value);
        }
        if name == "camera" {
            let serial = attrs
                .get("serial")
                .cloned()
                .unwrap_or_else(|| format!("camera{}", cameras.len()));
            cameras.push((serial, BTreeMap::new()));
            inside_camera = !closes;
        } else if inside_camera && matches!(name.as_str(), "fov_video" | "intrinsic" | "transform")
        {
            if let Some((_, parts)) = cameras.last_mut() {
                parts.insert(name, attrs);
            }
        }
    }
    let mut out = Vec::new();
    for (serial, parts) in &cameras {
        let get = |part: &str, key: &str| -> Result<f64, CalibError> {
            let where_ = format!("camera {serial:?} {part} {key}");
            let v = parts
                .get(part)
                .ok_or_else(|| CalibError::format(path, &where_, format!("missing <{part}>")))?
                .get(key)
                .ok_or_else(|| CalibError::format(path, &where_, "missing attribute"))?;
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    CalibError::format(path, &where_, format!("{v:?} is not a finite number"))
                })
        };
        let (left, top) = (get("fov_video", "left")?, get("fov_video", "top")?);
        let (w, h) = (
            get("fov_video", "right")? - left,
            get("fov_video", "bottom")? - top,
        );
        if w <= 0.0 || h <= 0.0 {
            return Err(CalibError::format(
                path,
                format!("camera {serial:?} fov_video"),
                "right must exceed left and bottom exceed top",
            ));
        }
        let sub = |key: &str| get("intrinsic", key).map(|v| v / SUBPIXELS);
        let mut rows = [[0.0; 3]; 3];
        for (r, row) in rows.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = get("transform", &format!("r{}{}", r + 1, c + 1))?;
            }
        }
        let q = rotation_from_rows(rows, path, &format!("camera {serial:?} transform r11…r33"))?;
        let position = DVec3::new(
            get("transform", "x")?,
            get("transform", "y")?,
            get("transform", "z")?,
        ) * 1e-3;
        // QTM's camera looks down −z with y up; rigtrack's (OpenCV's) down +z with y down.
        let flip = DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
        let rotation = flip * q;
        out.push(ImportedCamera {
            name: serial.clone(),
            size: (w as u32, h as u32),
            focal: [
                sub("focalLengthU")?,
                sub("focalLengthV")?,
                sub("centerPointU")? - left,
                sub("centerPointV")? - top,
            ],
            distortion: Distortion {
                k1: sub("radialDistortion1")?,
                k2: sub("radialDistortion2")?,
                p1: sub("tangentalDistortion1")?,
                p2: sub("tangentalDistortion2")?,
                ..Distortion::default()
            },
            rotation,
            // Metres already: the unit option does not apply.
            translation: -(rotation * position),
        });
    }
    if out.is_empty() {
        return Err(CalibError::format(
            path,
            "cameras",
            "no <camera> elements: not a QTM calibration export",
        ));
    }
    Ok(out)
}
