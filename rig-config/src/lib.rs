//! The rigtrack rig file: a TOML description of a camera rig, the capture volume, the subject
//! and the tracker settings, with validation that reports every problem at once, each with
//! `file:line:column`, the field path and an actionable message.
//!
//! Load a rig with [`load_rig`] (from a file) or [`parse_rig`] (from text). The result is a
//! validated [`Rig`] whose values are in SI units (metres, seconds, radians, pixels) unless a
//! field name says otherwise (`_us` is microseconds).

mod location;
mod raw;
mod schema;
mod validate;

pub use location::{Problem, RigError};
pub use schema::{
    Camera, CameraSource, Distortion, Extrinsics, Intrinsics, OutputSink, PixelFormat,
    PriorSettings, Rig, SegmentOverride, Subject, SyncSettings, TrackerSettings, Volume,
    SEGMENT_NAMES,
};

use std::path::Path;

/// The embedded default rig (`rigs/sim-4cam.toml`): four simulated 640×480 60 fps cameras on a
/// ring around a 5 × 2 × 5 m volume. `cargo run --release` with no arguments uses it.
pub const DEFAULT_RIG_TOML: &str = include_str!("../rigs/sim-4cam.toml");

/// The name under which the embedded default rig reports its problems.
pub const DEFAULT_RIG_NAME: &str = "<embedded sim-4cam.toml>";

/// Reads and validates the rig file at `path`. Relative `replay:` directories are resolved
/// against the file's own directory.
pub fn load_rig(path: &Path) -> Result<Rig, RigError> {
    let bytes = std::fs::read(path).map_err(|source| RigError::Io {
        file: path.display().to_string(),
        source,
    })?;
    let base_dir = path.parent().unwrap_or_else(|| Path::new("."));
    parse_rig_bytes(&bytes, &path.display().to_string(), base_dir)
}

/// Validates rig-file text. `file` names the source in error messages; `base_dir` resolves
/// relative `replay:` directories.
pub fn parse_rig(text: &str, file: &str, base_dir: &Path) -> Result<Rig, RigError> {
    validate::parse_and_validate(text, file, base_dir)
}

/// Like [`parse_rig`], for raw bytes that may not even be UTF-8.
pub fn parse_rig_bytes(bytes: &[u8], file: &str, base_dir: &Path) -> Result<Rig, RigError> {
    match std::str::from_utf8(bytes) {
        Ok(text) => parse_rig(text, file, base_dir),
        Err(e) => {
            let (line, column) = location::line_column(bytes, e.valid_up_to());
            Err(RigError::Invalid {
                file: file.to_string(),
                problems: vec![Problem {
                    line,
                    column,
                    path: "(file)".to_string(),
                    message: "not a TOML file: invalid UTF-8".to_string(),
                }],
            })
        }
    }
}

/// The embedded default rig, validated.
pub fn default_rig() -> Result<Rig, RigError> {
    parse_rig(DEFAULT_RIG_TOML, DEFAULT_RIG_NAME, Path::new("."))
}
