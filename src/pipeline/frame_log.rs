//! `rigtrack run --frame-log FILE`: one CSV row per pose record naming the frames it came
//! from by content (each view's CRC-32), and one per frame set the background was learned
//! from, so a pose can be traced back to its images: for
//! example to match a live run against the same frames replayed from files, or to find the
//! frames behind a suspicious pose in a recording.

use crate::segment::FrameIn;
use crate::Error;
use firmware_host::PoseStatus;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Buffered so that rows cost no system call each (and nothing allocates per row).
const BUFFER_BYTES: usize = 64 * 1024;

/// The open frame log.
pub struct FrameLog {
    out: BufWriter<File>,
    path: PathBuf,
    /// The first write error; logging stops there and [`finish`](Self::finish) reports it.
    error: Option<std::io::Error>,
}

impl FrameLog {
    /// Creates `path` and writes the header: `seq,capture_us,status`, then
    /// `CAMERA_crc32` for each of `camera_ids`.
    pub fn create(path: &Path, camera_ids: &[String]) -> Result<Self, Error> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let mut out = BufWriter::with_capacity(BUFFER_BYTES, file);
        let header = (|| {
            write!(out, "seq,capture_us,status")?;
            for id in camera_ids {
                write!(out, ",{id}_crc32")?;
            }
            writeln!(out)
        })();
        header.map_err(|e| Error::io(path, e))?;
        Ok(FrameLog {
            out,
            path: path.to_path_buf(),
            error: None,
        })
    }

    /// Logs the pose record `seq` (capture time `capture_us`, µs) and the CRC-32 of each
    /// view's frame as 8 hex digits; a camera without a frame in the set gets an empty field.
    pub fn row(
        &mut self,
        seq: u32,
        capture_us: u64,
        status: PoseStatus,
        views: &[Option<FrameIn<'_>>],
    ) {
        self.write_row(Some(seq), capture_us, status_name(status), views);
    }

    /// Logs a frame set the background model learned from (no pose record, so no seq; status
    /// `Learning`).
    pub fn learning_row(&mut self, capture_us: u64, views: &[Option<FrameIn<'_>>]) {
        self.write_row(None, capture_us, "Learning", views);
    }

    fn write_row(
        &mut self,
        seq: Option<u32>,
        capture_us: u64,
        status: &str,
        views: &[Option<FrameIn<'_>>],
    ) {
        if self.error.is_some() {
            return;
        }
        let written = (|| {
            if let Some(seq) = seq {
                write!(self.out, "{seq}")?;
            }
            write!(self.out, ",{capture_us},{status}")?;
            for view in views {
                match view {
                    Some(frame) => write!(self.out, ",{:08x}", crc32fast::hash(frame.pixels))?,
                    None => write!(self.out, ",")?,
                }
            }
            writeln!(self.out)
        })();
        if let Err(e) = written {
            self.error = Some(e);
        }
    }

    /// Flushes the log; the first error of the run, naming the file, if any.
    pub fn finish(mut self) -> Result<(), Error> {
        if let Some(e) = self.error.take() {
            return Err(Error::io(&self.path, e));
        }
        self.out.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// The status as the pose records spell it.
fn status_name(status: PoseStatus) -> &'static str {
    match status {
        PoseStatus::Tracked => "Tracked",
        PoseStatus::Predicted => "Predicted",
        PoseStatus::Degraded => "Degraded",
        PoseStatus::Lost => "Lost",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_name_each_view_by_its_crc() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.csv");
        let ids = ["cam0".to_string(), "cam1".to_string()];
        let mut log = FrameLog::create(&path, &ids).unwrap();
        let frame = |pixels: &'static [u8]| {
            Some(FrameIn {
                pixels,
                sequence: 0,
                timestamp_us: 0,
            })
        };
        log.learning_row(500, &[frame(b"123456789"), frame(b"")]);
        log.row(0, 1000, PoseStatus::Tracked, &[frame(b"123456789"), None]);
        log.row(1, 2000, PoseStatus::Predicted, &[None, None]);
        log.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        // 0xcbf43926 is CRC-32's check value (of "123456789").
        assert_eq!(
            text,
            "seq,capture_us,status,cam0_crc32,cam1_crc32\n,500,Learning,cbf43926,00000000\n0,1000,Tracked,cbf43926,\n1,2000,Predicted,,\n"
        );
    }

    #[test]
    fn an_unwritable_path_is_named() {
        let err = FrameLog::create(Path::new("/nonexistent/dir/log.csv"), &[])
            .err()
            .unwrap();
        assert!(
            err.to_string().contains("/nonexistent/dir/log.csv"),
            "{err}"
        );
    }
}
