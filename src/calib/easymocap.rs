//! EasyMocap's `intri.yml` and `extri.yml` (OpenCV FileStorage YAML): `names` (the camera
//! ids, in order), per camera `K_n` (3 × 3) and `dist_n` in the intrinsics, `R_n` (Rodrigues
//! vector) or `Rot_n` (3 × 3) and `T_n` in the extrinsics, world → camera. The files carry no
//! image size: it is taken as 2·cx × 2·cy (rounded), or from `H_n` and `W_n` when present.

use super::opencv::{matrix, yaml_to_json};
use super::{distortion_from, read, rotation_from_rows, CalibError, ImportedCamera};
use crate::geometry::rotation::rotvec_to_mat3;
use glam::DVec3;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// True when `path` looks like an EasyMocap file (named intri or extri).
pub fn is_easymocap(path: &Path) -> bool {
    path.file_stem()
        .map(|s| s.to_string_lossy().to_lowercase())
        .is_some_and(|s| s == "intri" || s == "extri")
}

/// The cameras of an `intri.yml` and `extri.yml` pair (in any order).
pub fn read_files(files: &[PathBuf]) -> Result<Vec<ImportedCamera>, CalibError> {
    let find = |stem: &str| {
        files
            .iter()
            .find(|f| {
                f.file_stem()
                    .is_some_and(|s| s.to_string_lossy().eq_ignore_ascii_case(stem))
            })
            .ok_or_else(|| {
                CalibError::Usage(format!(
                    "the EasyMocap format needs intri.yml and extri.yml (no {stem}.yml given)"
                ))
            })
    };
    let (intri_path, extri_path) = (find("intri")?, find("extri")?);
    let intri = yaml_to_json(intri_path, &read(intri_path)?)?;
    let extri = yaml_to_json(extri_path, &read(extri_path)?)?;
    let names: Vec<String> = intri
        .get("names")
        .and_then(Value::as_array)
        .ok_or_else(|| {
            CalibError::format(intri_path, "names", "missing (the list of camera names)")
        })?
        .iter()
        .map(|n| match n {
            Value::String(s) => s.clone(),
            other => other.to_string(),
        })
        .collect();
    let mut out = Vec::new();
    for name in &names {
        let k = matrix(&intri, intri_path, &format!("K_{name}"), 3, 3)?.ok_or_else(|| {
            CalibError::format(
                intri_path,
                format!("K_{name}"),
                "missing: every camera in names needs K_, dist_",
            )
        })?;
        let dist = matrix(&intri, intri_path, &format!("dist_{name}"), 0, 0)?.unwrap_or_default();
        let rotation = if let Some(r) = matrix(&extri, extri_path, &format!("Rot_{name}"), 3, 3)? {
            rotation_from_rows(
                [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
                extri_path,
                &format!("Rot_{name}"),
            )?
        } else if let Some(r) = matrix(&extri, extri_path, &format!("R_{name}"), 3, 1)? {
            rotvec_to_mat3(DVec3::new(r[0], r[1], r[2]))
        } else {
            return Err(CalibError::format(
                extri_path,
                format!("R_{name}"),
                "missing: give R_ (Rodrigues) or Rot_ (3 × 3) and T_",
            ));
        };
        let t = matrix(&extri, extri_path, &format!("T_{name}"), 3, 1)?.ok_or_else(|| {
            CalibError::format(extri_path, format!("T_{name}"), "missing (the translation)")
        })?;
        let size = |key: &str, fallback: f64| {
            intri
                .get(format!("{key}_{name}"))
                .and_then(Value::as_u64)
                .map_or((2.0 * fallback).round().max(1.0) as u32, |v| v as u32)
        };
        out.push(ImportedCamera {
            name: name.clone(),
            size: (size("W", k[2]), size("H", k[5])),
            focal: [k[0], k[4], k[2], k[5]],
            distortion: distortion_from(&dist, false, intri_path, &format!("dist_{name}"))?,
            rotation,
            translation: DVec3::new(t[0], t[1], t[2]),
        });
    }
    Ok(out)
}
