//! OpenSim's TRC marker file (tab-separated text): the header lines OpenSim reads
//! (`PathFileType 4 (X/Y/Z)`, the rates, frame and marker counts and `mm`), the marker names
//! each over its three columns, then per frame set its number (from 1), its time (s, from 0)
//! and every marker's X Y Z in millimetres, world frame y up (OpenSim's too). A frame set
//! without a pose leaves its markers' cells empty, which OpenSim reads as missing. Written
//! here rather than with `c3dio`'s TRC writer, which has no missing markers and starts the
//! time at one frame period.

use super::markers::MarkerFrames;
use crate::Error;
use std::fmt::Write as _;
use std::path::Path;

/// The TRC text of `markers`, naming the file `file_name` in its first line.
pub fn trc_text(markers: &MarkerFrames, file_name: &str) -> String {
    let n = markers.labels.len();
    let frames = markers.frames.len();
    let rate = markers.rate;
    let mut out = String::with_capacity(64 * (frames + 4) * (n + 1));
    let _ = writeln!(out, "PathFileType\t4\t(X/Y/Z)\t{file_name}");
    out.push_str(
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n",
    );
    let _ = writeln!(
        out,
        "{rate:.4}\t{rate:.4}\t{frames}\t{n}\tmm\t{rate:.4}\t1\t{frames}"
    );
    out.push_str("Frame#\tTime");
    for label in &markers.labels {
        let _ = write!(out, "\t{label}\t\t");
    }
    out.push_str("\n\t");
    for k in 1..=n {
        let _ = write!(out, "\tX{k}\tY{k}\tZ{k}");
    }
    out.push_str("\n\n");
    for (i, frame) in markers.frames.iter().enumerate() {
        let _ = write!(out, "{}\t{:.6}", i + 1, i as f64 / rate);
        for k in 0..n {
            match frame.as_ref().and_then(|f| f.get(k)) {
                Some(p) => {
                    let mm = *p * 1000.0;
                    let _ = write!(out, "\t{:.4}\t{:.4}\t{:.4}", mm.x, mm.y, mm.z);
                }
                None => out.push_str("\t\t\t"),
            }
        }
        out.push('\n');
    }
    out
}

/// Writes `markers` as a TRC file at `path`.
pub fn write_trc(path: &Path, markers: &MarkerFrames) -> Result<(), Error> {
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    std::fs::write(path, trc_text(markers, &name)).map_err(|e| Error::io(path, e))
}
