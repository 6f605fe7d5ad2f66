//! Importing the camera calibrations labs already have: each format's reader gives the same
//! [`ImportedCamera`]s (intrinsics, lens model, world → camera rotation and translation in
//! metres, in the source's world frame), and [`rig_text`] writes them as a rig file.
//!
//! | format | files | extrinsics | unit |
//! |---|---|---|---|
//! | anipose / aniposelib, FreeMoCap (`anipose`) | `calibration.toml`: `[cam_N]` with `name`, `size`, `matrix`, `distortions`, `rotation` (Rodrigues), `translation` | world → camera | the board's: often mm (`--unit`) |
//! | Pose2Sim (`pose2sim`) | `Calib.toml`: the same, and `fisheye = true` for four fisheye coefficients | world → camera | metres |
//! | OpenCV FileStorage (`opencv`) | one YAML (`%YAML:1.0`, `!!opencv-matrix`), XML or JSON file per camera: `camera_matrix`, `distortion_coefficients`, `rvec`/`tvec` or `R`/`T`, `image_width`/`image_height` | world → camera | as written (`--unit`) |
//! | EasyMocap (`easymocap`) | `intri.yml` (`names`, `K_n`, `dist_n`) and `extri.yml` (`R_n` Rodrigues or `Rot_n`, `T_n`); the image size is 2·cx × 2·cy unless `W_n`/`H_n` are given | world → camera | as calibrated (`--unit`) |
//! | Qualisys QTM (`qualisys`) | `.qca.txt` XML: per `camera` (by `serial`) `fov_video`, `intrinsic` in 1/64 px, `transform` (position in mm, `r11 … r33`), as Pose2Sim's converter reads them | camera position and orientation, converted | mm (converted; `--unit` does not apply); z up: `--up z` |
//! | COLMAP (`colmap`) | `cameras.txt` and `images.txt`: one image per camera, quaternion scalar first | world → camera | as reconstructed (`--unit`) |
//!
//! The number of distortion coefficients chooses the lens model where the format does not say:
//! 4 or 5 Brown–Conrady (OpenCV's order), 8 rational, and 4 with `fisheye = true` (or COLMAP's
//! `OPENCV_FISHEYE`) Kannala–Brandt.

pub mod anipose;
pub mod colmap;
pub mod easymocap;
pub mod opencv;
pub mod qualisys;
pub mod write;

use glam::{DMat3, DVec3};
use rig_config::{Distortion, LensModel};
use std::path::{Path, PathBuf};

pub use write::{rig_text, RigTemplate};

/// One camera as a calibration file gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedCamera {
    /// The source's name for the camera (the rig's camera id).
    pub name: String,
    /// Image width and height, pixels.
    pub size: (u32, u32),
    /// Focal lengths and principal point, pixels: fx, fy, cx, cy.
    pub focal: [f64; 4],
    /// The lens.
    pub distortion: Distortion,
    /// World → camera rotation.
    pub rotation: DMat3,
    /// World → camera translation, metres.
    pub translation: DVec3,
}

impl ImportedCamera {
    /// The camera centre in world coordinates, metres.
    pub fn centre(&self) -> DVec3 {
        -(self.rotation.transpose() * self.translation)
    }
}

/// A calibration file that is not what it claims to be.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// The file's content is wrong.
    #[error("{}: {where_}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// The line, key or section.
        where_: String,
        /// What was expected.
        message: String,
    },
    /// The files given do not make a calibration (unknown format, wrong count).
    #[error("{0}")]
    Usage(String),
}

impl CalibError {
    /// A format error in `path` at `where_`.
    pub fn format(path: &Path, where_: impl Into<String>, message: impl Into<String>) -> Self {
        CalibError::Format {
            path: path.to_path_buf(),
            where_: where_.into(),
            message: message.into(),
        }
    }
}

/// Reads a file's text.
pub(crate) fn read(path: &Path) -> Result<String, CalibError> {
    std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The calibration formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Recognise the format from the files.
    Auto,
    /// anipose / aniposelib / FreeMoCap `calibration.toml`.
    Anipose,
    /// Pose2Sim `Calib.toml`.
    Pose2sim,
    /// OpenCV FileStorage YAML, XML or JSON, one file per camera.
    Opencv,
    /// COLMAP `cameras.txt` and `images.txt`.
    Colmap,
    /// EasyMocap `intri.yml` and `extri.yml`.
    Easymocap,
    /// Qualisys QTM `.qca.txt` (XML).
    Qualisys,
}

/// The length unit of the source's translations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Unit {
    /// Metres.
    M,
    /// Millimetres.
    Mm,
}

impl Unit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            Unit::M => 1.0,
            Unit::Mm => 1e-3,
        }
    }
}

/// Which format `files` are in (for [`Format::Auto`]).
pub fn recognise(files: &[PathBuf]) -> Result<Format, CalibError> {
    let names: Vec<String> = files
        .iter()
        .map(|f| {
            f.file_name()
                .map(|n| n.to_string_lossy().to_lowercase())
                .unwrap_or_default()
        })
        .collect();
    if names.iter().any(|n| n == "cameras.txt") && names.iter().any(|n| n == "images.txt") {
        return Ok(Format::Colmap);
    }
    if files.iter().any(|f| easymocap::is_easymocap(f)) {
        return Ok(Format::Easymocap);
    }
    let first = files
        .first()
        .ok_or_else(|| CalibError::Usage("no calibration file given".into()))?;
    let text = read(first)?;
    let ext = first
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext == "toml" {
        return Ok(if text.contains("fisheye") {
            Format::Pose2sim
        } else {
            Format::Anipose
        });
    }
    if names[0].ends_with(".qca.txt")
        || (text.contains("<calibration") && text.contains("<cameras"))
    {
        return Ok(Format::Qualisys);
    }
    if text.contains("camera_matrix") {
        return Ok(Format::Opencv);
    }
    Err(CalibError::Usage(format!(
        "{}: not a calibration format rigtrack knows (anipose or Pose2Sim TOML, OpenCV FileStorage YAML, XML or JSON with camera_matrix, EasyMocap intri.yml + extri.yml, Qualisys .qca.txt, COLMAP cameras.txt + images.txt); give --format",
        first.display()
    )))
}

/// Reads the cameras of `files` in `format` (translations in `unit`, made metres).
pub fn import(
    files: &[PathBuf],
    format: Format,
    unit: Unit,
) -> Result<Vec<ImportedCamera>, CalibError> {
    let format = match format {
        Format::Auto => recognise(files)?,
        f => f,
    };
    let mut cameras = match format {
        Format::Anipose | Format::Pose2sim => {
            let [file] = files else {
                return Err(CalibError::Usage(format!(
                    "the {format:?} format is one calibration.toml or Calib.toml file (got {})",
                    files.len()
                )));
            };
            anipose::read_file(file)?
        }
        Format::Opencv => files
            .iter()
            .map(|f| opencv::read_file(f))
            .collect::<Result<Vec<_>, _>>()?,
        Format::Colmap => colmap::read_files(files)?,
        Format::Easymocap => easymocap::read_files(files)?,
        Format::Qualisys => {
            let [file] = files else {
                return Err(CalibError::Usage(format!(
                    "the Qualisys format is one .qca.txt file (got {})",
                    files.len()
                )));
            };
            qualisys::read_file(file)?
        }
        Format::Auto => unreachable!("resolved above"),
    };
    // A QTM file states its unit (mm) and is converted as it is read.
    let scale = if format == Format::Qualisys {
        1.0
    } else {
        unit.metres()
    };
    for c in &mut cameras {
        c.translation *= scale;
        check_camera(c)?;
    }
    if cameras.is_empty() {
        return Err(CalibError::Usage("the calibration has no cameras".into()));
    }
    Ok(cameras)
}

/// The lens model a list of coefficients means (`fisheye`: four fisheye ones).
pub(crate) fn distortion_from(
    coefficients: &[f64],
    fisheye: bool,
    path: &Path,
    key: &str,
) -> Result<Distortion, CalibError> {
    let c = |i: usize| coefficients.get(i).copied().unwrap_or(0.0);
    if coefficients.iter().any(|v| !v.is_finite()) {
        return Err(CalibError::format(
            path,
            key,
            "distortion coefficients must be finite numbers",
        ));
    }
    let d = match (fisheye, coefficients.len()) {
        (true, 4) => Distortion {
            model: LensModel::Fisheye,
            k1: c(0),
            k2: c(1),
            k3: c(2),
            k4: c(3),
            ..Distortion::default()
        },
        // A rational lens whose denominator is 1 is Brown–Conrady's (COLMAP's FULL_OPENCV
        // writes every lens so).
        (false, n)
            if matches!(n, 0 | 4 | 5) || (n == 8 && c(5) == 0.0 && c(6) == 0.0 && c(7) == 0.0) =>
        {
            Distortion {
                model: LensModel::Pinhole,
                k1: c(0),
                k2: c(1),
                p1: c(2),
                p2: c(3),
                k3: c(4),
                ..Distortion::default()
            }
        }
        (false, 8) => Distortion {
            model: LensModel::Rational,
            k1: c(0),
            k2: c(1),
            p1: c(2),
            p2: c(3),
            k3: c(4),
            k4: c(5),
            k5: c(6),
            k6: c(7),
        },
        (fisheye, n) => {
            return Err(CalibError::format(
                path,
                key,
                format!(
                    "{n} distortion coefficients: expected {}",
                    if fisheye {
                        "4 for a fisheye lens (k1 k2 k3 k4)"
                    } else {
                        "4 or 5 (k1 k2 p1 p2 [k3]) or 8 (rational: k1 k2 p1 p2 k3 k4 k5 k6)"
                    }
                ),
            ))
        }
    };
    Ok(d)
}

/// A 3 × 3 rotation from its rows, refused when it is not one (orthonormal, determinant 1,
/// to 10⁻⁶).
pub(crate) fn rotation_from_rows(
    rows: [[f64; 3]; 3],
    path: &Path,
    key: &str,
) -> Result<DMat3, CalibError> {
    let m = DMat3::from_cols_array_2d(&rows).transpose();
    let orthonormal = (m * m.transpose() - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .all(|v| v.abs() < 1e-6);
    if !orthonormal || (m.determinant() - 1.0).abs() > 1e-6 {
        return Err(CalibError::format(
            path,
            key,
            format!(
                "not a rotation matrix (R·Rᵀ must be the identity and det R = 1; det = {:.6})",
                m.determinant()
            ),
        ));
    }
    Ok(m)
}

fn check_camera(c: &ImportedCamera) -> Result<(), CalibError> {
    let bad = |m: String| CalibError::Usage(format!("camera {:?}: {m}", c.name));
    let [fx, fy, cx, cy] = c.focal;
    if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
        return Err(bad(format!(
            "focal lengths must be positive (got {fx}, {fy})"
        )));
    }
    if !(cx.is_finite() && cy.is_finite() && c.translation.is_finite()) {
        return Err(bad(
            "the principal point and translation must be finite".into()
        ));
    }
    if c.size.0 == 0 || c.size.1 == 0 {
        return Err(bad(format!(
            "image size {}x{} is empty",
            c.size.0, c.size.1
        )));
    }
    Ok(())
}
