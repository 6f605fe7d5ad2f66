//! COLMAP's text model: `cameras.txt` (`CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`) and
//! `images.txt` (`IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`, then a line of 2D points),
//! world → camera with the quaternion's scalar first. One image per rig camera; the camera is
//! named after its image's file name without the extension, in `images.txt`'s order.
//! Models: `SIMPLE_PINHOLE`, `PINHOLE`, `SIMPLE_RADIAL`, `RADIAL`, `OPENCV`, `FULL_OPENCV`,
//! `OPENCV_FISHEYE`.

use super::{distortion_from, read, CalibError, ImportedCamera};
use glam::{DMat3, DQuat, DVec3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One `cameras.txt` entry.
struct Intrinsic {
    size: (u32, u32),
    focal: [f64; 4],
    coefficients: Vec<f64>,
    fisheye: bool,
}

/// The cameras of a `cameras.txt` and `images.txt` pair (given in any order).
pub fn read_files(files: &[PathBuf]) -> Result<Vec<ImportedCamera>, CalibError> {
    let find = |name: &str| {
        files
            .iter()
            .find(|f| f.file_name().is_some_and(|n| n.eq_ignore_ascii_case(name)))
            .ok_or_else(|| {
                CalibError::Usage(format!(
                    "the COLMAP format needs cameras.txt and images.txt (no {name} given)"
                ))
            })
    };
    let cameras_path = find("cameras.txt")?;
    let images_path = find("images.txt")?;
    let intrinsics = read_cameras(cameras_path)?;
    let text = read(images_path)?;
    let mut out = Vec::new();
    let mut expect_points = false;
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.starts_with('#') {
            continue;
        }
        // Every image line is followed by its 2D points' line (which may be empty).
        if expect_points {
            expect_points = false;
            continue;
        }
        if line.is_empty() {
            continue;
        }
        expect_points = true;
        let at = format!("line {}", n + 1);
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 10 {
            return Err(CalibError::format(
                images_path,
                at,
                "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME",
            ));
        }
        let num = |i: usize| -> Result<f64, CalibError> {
            f[i].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    CalibError::format(
                        images_path,
                        &at,
                        format!("field {}: {:?} is not a number", i + 1, f[i]),
                    )
                })
        };
        let q = DQuat::from_xyzw(num(2)?, num(3)?, num(4)?, num(1)?);
        if (q.length() - 1.0).abs() > 1e-3 {
            return Err(CalibError::format(
                images_path,
                &at,
                format!(
                    "the quaternion QW QX QY QZ must have unit length (got {:.4})",
                    q.length()
                ),
            ));
        }
        let camera_id: u64 = f[8].parse().map_err(|_| {
            CalibError::format(
                images_path,
                &at,
                format!("CAMERA_ID {:?} is not an integer", f[8]),
            )
        })?;
        let k = intrinsics.get(&camera_id).ok_or_else(|| {
            CalibError::format(
                images_path,
                &at,
                format!("CAMERA_ID {camera_id} is not in cameras.txt"),
            )
        })?;
        let name = Path::new(f[9])
            .file_stem()
            .map_or_else(|| f[9].to_string(), |s| s.to_string_lossy().into_owned());
        out.push(ImportedCamera {
            name,
            size: k.size,
            focal: k.focal,
            distortion: distortion_from(
                &k.coefficients,
                k.fisheye,
                cameras_path,
                &format!("CAMERA_ID {camera_id}"),
            )?,
            rotation: DMat3::from_quat(q.normalize()),
            translation: DVec3::new(num(5)?, num(6)?, num(7)?),
        });
    }
    Ok(out)
}

fn read_cameras(path: &Path) -> Result<BTreeMap<u64, Intrinsic>, CalibError> {
    let text = read(path)?;
    let mut out = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = format!("line {}", n + 1);
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 5 {
            return Err(CalibError::format(
                path,
                at,
                "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS...",
            ));
        }
        let id: u64 = f[0].parse().map_err(|_| {
            CalibError::format(path, &at, format!("CAMERA_ID {:?} is not an integer", f[0]))
        })?;
        let size = match (f[2].parse::<u32>(), f[3].parse::<u32>()) {
            (Ok(w), Ok(h)) => (w, h),
            _ => {
                return Err(CalibError::format(
                    path,
                    &at,
                    "WIDTH and HEIGHT must be whole numbers",
                ))
            }
        };
        let p: Vec<f64> = f[4..]
            .iter()
            .map(|s| s.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| CalibError::format(path, &at, "PARAMS must be numbers"))?;
        let (count, focal, coefficients, fisheye): (usize, [usize; 4], &[usize], bool) = match f[1] {
            "SIMPLE_PINHOLE" => (3, [0, 0, 1, 2], &[], false),
            "PINHOLE" => (4, [0, 1, 2, 3], &[], false),
            "SIMPLE_RADIAL" => (4, [0, 0, 1, 2], &[3], false),
            "RADIAL" => (5, [0, 0, 1, 2], &[3, 4], false),
            "OPENCV" => (8, [0, 1, 2, 3], &[4, 5, 6, 7], false),
            "FULL_OPENCV" => (12, [0, 1, 2, 3], &[4, 5, 6, 7, 8, 9, 10, 11], false),
            "OPENCV_FISHEYE" => (8, [0, 1, 2, 3], &[4, 5, 6, 7], true),
            other => {
                return Err(CalibError::format(
                    path,
                    &at,
                    format!("camera model {other:?} is not supported (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV, OPENCV_FISHEYE)"),
                ))
            }
        };
        if p.len() != count {
            return Err(CalibError::format(
                path,
                &at,
                format!("{} takes {count} parameters (got {})", f[1], p.len()),
            ));
        }
        let mut c: Vec<f64> = coefficients.iter().map(|&i| p[i]).collect();
        // SIMPLE_RADIAL and RADIAL give radial terms only: pad to Brown–Conrady's k1 k2 p1 p2.
        if !fisheye && !c.is_empty() && c.len() < 4 {
            c.resize(4, 0.0);
        }
        out.insert(
            id,
            Intrinsic {
                size,
                focal: focal.map(|i| p[i]),
                coefficients: c,
                fisheye,
            },
        );
    }
    Ok(out)
}
