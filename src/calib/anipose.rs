//! anipose / aniposelib / FreeMoCap `calibration.toml` and Pose2Sim `Calib.toml`: one table
//! per camera (any name but `metadata`) with `name`, `size = [w, h]`, `matrix` (3 × 3),
//! `distortions`, `rotation` (Rodrigues vector) and `translation`, world → camera; Pose2Sim
//! adds `fisheye`.

use super::{distortion_from, read, CalibError, ImportedCamera};
use crate::geometry::rotation::rotvec_to_mat3;
use glam::DVec3;
use std::path::Path;

/// The cameras of one anipose or Pose2Sim file, in the file's order.
pub fn read_file(path: &Path) -> Result<Vec<ImportedCamera>, CalibError> {
    let text = read(path)?;
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let line = e
            .span()
            .map(|s| text[..s.start].lines().count().max(1))
            .unwrap_or(0);
        CalibError::format(
            path,
            format!("line {line}"),
            format!("not valid TOML: {}", e.message()),
        )
    })?;
    let mut cameras = Vec::new();
    for (section, value) in &table {
        if section == "metadata" {
            continue;
        }
        let Some(cam) = value.as_table() else {
            continue;
        };
        let key = |k: &str| format!("[{section}] {k}");
        let numbers = |k: &str| -> Result<Vec<f64>, CalibError> {
            let v = cam
                .get(k)
                .ok_or_else(|| CalibError::format(path, key(k), "missing"))?;
            let list = v
                .as_array()
                .ok_or_else(|| CalibError::format(path, key(k), "expected a list of numbers"))?;
            list.iter()
                .map(|x| {
                    x.as_float()
                        .or_else(|| x.as_integer().map(|i| i as f64))
                        .ok_or_else(|| CalibError::format(path, key(k), "expected numbers"))
                })
                .collect()
        };
        let matrix = cam
            .get("matrix")
            .and_then(|m| m.as_array())
            .ok_or_else(|| {
                CalibError::format(path, key("matrix"), "missing or not a 3 × 3 list")
            })?;
        let mut k = [[0.0; 3]; 3];
        if matrix.len() != 3 {
            return Err(CalibError::format(
                path,
                key("matrix"),
                format!("expected 3 rows (got {})", matrix.len()),
            ));
        }
        for (r, row) in matrix.iter().enumerate() {
            let row = row.as_array().filter(|r| r.len() == 3).ok_or_else(|| {
                CalibError::format(path, key("matrix"), format!("row {r}: expected 3 numbers"))
            })?;
            for (c, x) in row.iter().enumerate() {
                k[r][c] = x
                    .as_float()
                    .or_else(|| x.as_integer().map(|i| i as f64))
                    .ok_or_else(|| CalibError::format(path, key("matrix"), "expected numbers"))?;
            }
        }
        let size = numbers("size")?;
        let [w, h] = size[..] else {
            return Err(CalibError::format(
                path,
                key("size"),
                "expected [width, height]",
            ));
        };
        let rotation = numbers("rotation")?;
        let translation = numbers("translation")?;
        let (Ok(r), Ok(t)) = (
            <[f64; 3]>::try_from(rotation.as_slice()),
            <[f64; 3]>::try_from(translation.as_slice()),
        ) else {
            return Err(CalibError::format(
                path,
                key("rotation"),
                "rotation and translation must be three numbers each",
            ));
        };
        let r = DVec3::from_array(r);
        if !r.is_finite() || r.length() > std::f64::consts::PI + 1e-6 {
            return Err(CalibError::format(
                path,
                key("rotation"),
                "a Rodrigues vector of finite numbers, its length the angle (≤ π radians)",
            ));
        }
        let fisheye = cam
            .get("fisheye")
            .and_then(|f| f.as_bool())
            .unwrap_or(false);
        let name = cam
            .get("name")
            .and_then(|n| n.as_str())
            .map_or_else(|| section.clone(), str::to_string);
        cameras.push(ImportedCamera {
            name,
            size: (w.max(0.0) as u32, h.max(0.0) as u32),
            focal: [k[0][0], k[1][1], k[0][2], k[1][2]],
            distortion: distortion_from(
                &numbers("distortions")?,
                fisheye,
                path,
                &key("distortions"),
            )?,
            rotation: rotvec_to_mat3(r),
            translation: DVec3::from_array(t),
        });
    }
    if cameras.is_empty() {
        return Err(CalibError::format(
            path,
            "(file)",
            "no camera tables: expected [cam_0] ... with name, size, matrix, distortions, rotation, translation",
        ));
    }
    Ok(cameras)
}
