//! The rigtrack rig file: a TOML description of a camera rig, the capture volume, the subject
//! and the tracker settings, with validation that reports every problem at once, each with
//! `file:line:column`, the field path and an actionable message.
//!
//! Load a rig with [`load_rig`] (from a file) or [`parse_rig`] (from text). The result is a
//! validated [`Rig`] whose values are in SI units (metres, seconds, radians, pixels) unless a
//! field name says otherwise (`_us` is microseconds).

#![warn(missing_docs)]

pub mod faults;
mod location;
mod raw;
mod schema;
mod validate;
mod warnings;

pub use location::{Problem, RigError};
pub use schema::{
    BodyTemplate, BvhMapping, Camera, CameraSource, Distortion, Extrinsics, Intrinsics, LensModel,
    OutputSink, PixelFormat, PriorSettings, Rig, SegmentOverride, SegmentationSettings,
    SimClothing, SimSettings, SimSubject, Subject, SubjectModel, SyncSettings, TrackerSettings,
    Volume, BUILD_TARGETS, DEFAULT_SKIN_CB, DEFAULT_SKIN_CR, SEGMENT_NAMES,
};
pub use validate::{check_link_budget, parse_output_sink};
pub use warnings::{
    rig_warnings, FARTHEST_CAMERA_M, LARGEST_VOLUME_SIDE_M, SMALLEST_VOLUME_SIDE_M,
};

use std::path::Path;

/// The embedded default rig (`rigs/sim-4cam.toml`): four simulated 640×480 60 fps cameras on a
/// ring around a 5 × 2 × 5 m volume. `cargo run --release` with no arguments uses it.
pub const DEFAULT_RIG_TOML: &str = include_str!("../rigs/sim-4cam.toml");

/// The name under which the embedded default rig reports its problems.
pub const DEFAULT_RIG_NAME: &str = "<embedded sim-4cam.toml>";

/// The eight-camera simulated rig (`rigs/sim-8cam.toml`), embedded for the evaluation suite.
pub const SIM_8CAM_TOML: &str = include_str!("../rigs/sim-8cam.toml");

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

/// Rewrites the `source` of every camera in rig-file `text` (in camera order), keeping every
/// other byte (comments, layout) as written. Used by `rigtrack record` to write a rig that
/// replays the recording. `sources` must have one entry per camera.
pub fn rewrite_camera_sources(
    text: &str,
    file: &str,
    sources: &[String],
) -> Result<String, RigError> {
    let doc = toml::de::DeTable::parse(text).map_err(|e| location::syntax_error(text, file, &e))?;
    let index = location::SpanIndex::build(&doc);
    let mut spans = Vec::with_capacity(sources.len());
    for (i, source) in sources.iter().enumerate() {
        let path = format!("camera[{i}].source");
        match index.exact_value_span(&path) {
            Some(span) => spans.push((span, source)),
            None => {
                return Err(RigError::Invalid {
                    file: file.to_string(),
                    problems: vec![Problem {
                        line: 1,
                        column: 1,
                        path,
                        message: "missing (cannot rewrite the source)".to_string(),
                    }],
                })
            }
        }
    }
    spans.sort_by_key(|(span, _)| std::cmp::Reverse(span.start));
    let mut out = text.to_string();
    for (span, source) in spans {
        out.replace_range(span, &format!("{source:?}"));
    }
    Ok(out)
}
