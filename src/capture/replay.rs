//! Replay of a recording made by `rigtrack record`: one camera's frames played back as a
//! [`FrameSource`] with their recorded sequence numbers, timestamps and flags.

use super::{CaptureError, FrameFormat, FrameMeta, FrameSource};
use rig_config::PixelFormat;
use std::path::{Path, PathBuf};

/// The index file of a recorded camera.
pub const INDEX_FILE: &str = "index.csv";
/// The header line of [`INDEX_FILE`].
pub const INDEX_HEADER: &str = "sequence,timestamp_us,bytes_used,error_flag,file";

/// One line of a camera's index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndexEntry {
    /// Driver sequence number.
    pub sequence: u64,
    /// Capture timestamp, microseconds.
    pub timestamp_us: u64,
    /// Valid bytes.
    pub bytes_used: usize,
    /// Error flag as delivered.
    pub error_flag: bool,
    /// Image file, relative to the camera directory.
    pub file: String,
}

/// A recorded camera played back.
pub struct ReplaySource {
    id: String,
    dir: PathBuf,
    format: FrameFormat,
    entries: Vec<IndexEntry>,
    next: usize,
    /// The ground-truth mask of the last frame, when the recording has one.
    mask: Option<Vec<u8>>,
    /// Ground-truth poses by frame number, from `../ground_truth/poses.csv` when present.
    poses: std::collections::BTreeMap<u64, crate::body::Pose>,
    last_sequence: Option<u64>,
    /// Every frame decoded up front ([`FrameSource::preload`]), one after another, so playing
    /// back costs a copy instead of a PNG decode.
    preloaded: Option<Vec<u8>>,
}

/// Reads `poses.csv` of a recording: a header `frame,<dof names>`, then one row per frame.
fn read_poses(
    path: &Path,
) -> Result<std::collections::BTreeMap<u64, crate::body::Pose>, CaptureError> {
    let mut out = std::collections::BTreeMap::new();
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(out);
    };
    for (i, line) in text.lines().enumerate().skip(1) {
        let mut fields = line.split(',');
        let bad = || {
            recording_error(
                path,
                format!("line {}: not a frame number followed by pose values", i + 1),
            )
        };
        let frame: u64 = fields.next().and_then(|f| f.parse().ok()).ok_or_else(bad)?;
        let values: Result<Vec<f64>, _> = fields.map(str::parse::<f64>).collect();
        let values = values.map_err(|_| bad())?;
        if values.iter().any(|v| !v.is_finite()) {
            return Err(bad());
        }
        out.insert(
            frame,
            crate::body::Pose::from_values(&values).ok_or_else(bad)?,
        );
    }
    Ok(out)
}

fn recording_error(file: &Path, message: impl Into<String>) -> CaptureError {
    CaptureError::Recording {
        file: file.display().to_string(),
        message: message.into(),
    }
}

/// Reads a camera index (`dir/index.csv`).
pub fn read_index(dir: &Path) -> Result<Vec<IndexEntry>, CaptureError> {
    let path = dir.join(INDEX_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| recording_error(&path, format!("cannot read the recording index: {e}")))?;
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == INDEX_HEADER => {}
        _ => {
            return Err(recording_error(
                &path,
                format!("line 1: expected the header `{INDEX_HEADER}`"),
            ))
        }
    }
    let mut entries = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let bad = |what: &str| recording_error(&path, format!("line {}: {what}", i + 1));
        let [seq, ts, used, err, file] = f[..] else {
            return Err(bad("expected 5 comma-separated fields"));
        };
        entries.push(IndexEntry {
            sequence: seq.parse().map_err(|_| bad("bad sequence number"))?,
            timestamp_us: ts.parse().map_err(|_| bad("bad timestamp"))?,
            bytes_used: used.parse().map_err(|_| bad("bad bytes_used"))?,
            error_flag: match err {
                "0" => false,
                "1" => true,
                _ => return Err(bad("error_flag must be 0 or 1")),
            },
            file: file.to_string(),
        });
    }
    Ok(entries)
}

impl ReplaySource {
    /// Opens the recorded camera in `dir` for a rig camera of `format`.
    pub fn open(id: &str, dir: &Path, format: FrameFormat) -> Result<Self, CaptureError> {
        Ok(ReplaySource {
            id: id.to_string(),
            dir: dir.to_path_buf(),
            format,
            entries: read_index(dir)?,
            next: 0,
            mask: None,
            poses: match dir.parent() {
                Some(p) => read_poses(&p.join("ground_truth").join("poses.csv"))?,
                None => Default::default(),
            },
            last_sequence: None,
            preloaded: None,
        })
    }
}

/// Decodes a recorded frame image into frame bytes: GREY frames are 8-bit grey PNGs, YUYV
/// frames 8-bit grey+alpha PNGs holding the YUYV byte pairs unchanged.
pub fn decode_frame(path: &Path, format: &FrameFormat, buf: &mut [u8]) -> Result<(), CaptureError> {
    let img = image::open(path)
        .map_err(|e| recording_error(path, format!("cannot decode the frame image: {e}")))?;
    if img.width() != format.width || img.height() != format.height {
        return Err(recording_error(
            path,
            format!(
                "frame is {}x{}, the rig camera is {}x{}",
                img.width(),
                img.height(),
                format.width,
                format.height
            ),
        ));
    }
    let bytes = match (format.pixel_format, img) {
        (PixelFormat::Grey, image::DynamicImage::ImageLuma8(g)) => g.into_raw(),
        (PixelFormat::Yuyv, image::DynamicImage::ImageLumaA8(g)) => g.into_raw(),
        (pf, other) => {
            return Err(recording_error(
                path,
                format!(
                    "image colour type {:?} does not hold {} frames",
                    other.color(),
                    pf.name()
                ),
            ))
        }
    };
    buf[..bytes.len()].copy_from_slice(&bytes);
    Ok(())
}

/// Encodes frame bytes as the PNG that [`decode_frame`] reads.
pub fn encode_frame(path: &Path, format: &FrameFormat, bytes: &[u8]) -> Result<(), CaptureError> {
    let (w, h) = (format.width, format.height);
    let n = format.frame_bytes();
    let result = match format.pixel_format {
        PixelFormat::Grey => {
            image::GrayImage::from_raw(w, h, bytes[..n].to_vec()).map(|i| i.save(path))
        }
        PixelFormat::Yuyv => {
            image::GrayAlphaImage::from_raw(w, h, bytes[..n].to_vec()).map(|i| i.save(path))
        }
    };
    match result {
        Some(Ok(())) => Ok(()),
        Some(Err(e)) => Err(recording_error(
            path,
            format!("cannot write the frame image: {e}"),
        )),
        None => Err(recording_error(
            path,
            "frame buffer is shorter than a frame",
        )),
    }
}

impl FrameSource for ReplaySource {
    fn camera_id(&self) -> &str {
        &self.id
    }

    fn preload(&mut self, budget_bytes: usize) -> Result<usize, CaptureError> {
        let bytes = self.format.frame_bytes();
        let remaining = self.entries.len().saturating_sub(self.next);
        let total = remaining.saturating_mul(bytes);
        if total > budget_bytes || self.next != 0 {
            return Ok(0);
        }
        let mut frames = vec![0u8; total];
        for (entry, chunk) in self.entries.iter().zip(frames.chunks_exact_mut(bytes)) {
            decode_frame(&self.dir.join(&entry.file), &self.format, chunk)?;
        }
        self.preloaded = Some(frames);
        // Ground-truth masks are not read back from memory: a preloaded replay is for running.
        self.mask = None;
        Ok(total)
    }

    fn ground_truth_mask(&self) -> Option<&[u8]> {
        self.mask.as_deref()
    }

    fn ground_truth_pose(&self) -> Option<crate::body::Pose> {
        self.last_sequence.and_then(|s| self.poses.get(&s).copied())
    }

    fn format(&self) -> FrameFormat {
        self.format
    }

    fn next_frame(&mut self, buf: &mut [u8]) -> Result<FrameMeta, CaptureError> {
        let needed = self.format.check_buffer(&self.id, buf)?;
        let Some(entry) = self.entries.get(self.next) else {
            return Err(CaptureError::EndOfStream {
                camera: self.id.clone(),
            });
        };
        let index = self.next;
        self.next += 1;
        self.last_sequence = Some(entry.sequence);
        if let Some(frames) = &self.preloaded {
            buf[..needed].copy_from_slice(&frames[index * needed..(index + 1) * needed]);
            return Ok(FrameMeta {
                sequence: entry.sequence,
                timestamp_us: entry.timestamp_us,
                bytes_used: entry.bytes_used.min(needed),
                error_flag: entry.error_flag,
                monotonic_clock: false,
            });
        }
        decode_frame(&self.dir.join(&entry.file), &self.format, buf)?;
        // `rigtrack record` keeps exact masks in ../ground_truth/<camera>/ under the same name.
        let gt = self
            .dir
            .parent()
            .map(|p| p.join("ground_truth").join(&self.id).join(&entry.file));
        self.mask = gt
            .and_then(|p| image::open(p).ok())
            .map(|m| m.into_luma8().into_raw())
            .filter(|m| m.len() == self.format.pixel_count());
        Ok(FrameMeta {
            sequence: entry.sequence,
            timestamp_us: entry.timestamp_us,
            bytes_used: entry.bytes_used.min(needed),
            error_flag: entry.error_flag,
            monotonic_clock: false,
        })
    }
}
