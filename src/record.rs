//! `rigtrack record`: writes every camera's frames of a simulated rig (one PNG per frame plus
//! an index of sequence numbers and timestamps), the ground truth (poses as CSV, exact masks
//! as PNG), and `rig.toml` pointing every camera at the recording so it can be replayed.
//! With `raw`, each camera's frames are also written back to back, as the camera delivers
//! them, to `CAMERA/frames.raw`: what `v4l2-ctl --stream-out-mmap --stream-from=FILE` plays
//! into a V4L2 output device.

use crate::capture::replay::{encode_frame, INDEX_FILE, INDEX_HEADER};
use crate::capture::sim::{SimCamera, SimWorld};
use crate::capture::{CaptureError, FrameSource};
use crate::motion::Motion;
use crate::Error;
use indicatif::{ProgressBar, ProgressStyle};
use rig_config::{CameraSource, Rig};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The name of a camera's raw frames, back to back, in its directory.
pub const RAW_FILE: &str = "frames.raw";

/// How to record.
#[derive(Debug, Clone, Copy, Default)]
pub struct RecordOptions {
    /// Frame sets to record; `None`: the whole motion.
    pub frames: Option<u64>,
    /// Show a progress bar on standard error.
    pub progress: bool,
    /// Also write each camera's raw frames back to back to `CAMERA/frames.raw`.
    pub raw: bool,
}

/// What a recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordSummary {
    /// Frame sets attempted.
    pub frame_sets: u64,
    /// Frames written per camera.
    pub frames_written: Vec<u64>,
    /// Frames the cameras did not deliver (drops, a stopped camera), per camera.
    pub frames_missing: Vec<u64>,
    /// The rig file that replays the recording.
    pub rig_file: PathBuf,
}

fn create_dir(path: &Path) -> Result<(), Error> {
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}

fn write(path: &Path, text: &str) -> Result<(), Error> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

/// Records `options.frames` frame sets (or the whole motion) of the simulated `rig`
/// performing `motion` into `out`. `rig_text` is the rig file as written, rewritten for
/// `out/rig.toml`.
pub fn record(
    rig: &Rig,
    rig_text: &str,
    rig_name: &str,
    motion: &Motion,
    out: &Path,
    options: RecordOptions,
) -> Result<RecordSummary, Error> {
    let RecordOptions {
        frames,
        progress,
        raw,
    } = options;
    if let Some(c) = rig.cameras.iter().find(|c| c.source != CameraSource::Sim) {
        return Err(Error::Unsupported(format!(
            "camera {}: `rigtrack record` records simulated cameras (source = \"sim\"); this one is {:?}",
            c.id, c.source
        )));
    }
    let world = Arc::new(SimWorld::new(rig, motion)?);
    let mut sources: Vec<SimCamera> = world.sources();
    let total = frames.unwrap_or(u64::MAX).min(world.frame_count(0));
    create_dir(out)?;
    let gt_dir = out.join("ground_truth");
    create_dir(&gt_dir)?;
    let mut indexes = Vec::with_capacity(sources.len());
    let mut raw_files = Vec::with_capacity(sources.len());
    for s in &sources {
        let dir = out.join(s.camera_id());
        create_dir(&dir)?;
        create_dir(&gt_dir.join(s.camera_id()))?;
        indexes.push(format!("{INDEX_HEADER}\n"));
        if raw {
            let path = dir.join(RAW_FILE);
            let file = std::fs::File::create(&path).map_err(|e| Error::io(&path, e))?;
            raw_files.push((std::io::BufWriter::new(file), path));
        }
    }
    let bar = if progress {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "recording {bar:40} {pos}/{len} frame sets ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut poses = String::from("frame");
    for name in world.rendered_body.skeleton.dof_names() {
        let _ = write!(poses, ",{name}");
    }
    poses.push('\n');
    // The rendered person's joint centres (world frame, metres): what a tracked BVH is scored
    // against, by anyone.
    let truth_skeleton = &world.rendered_body.skeleton;
    let mut joints = String::from("frame");
    for joint in truth_skeleton.joints() {
        let _ = write!(joints, ",{0}_x,{0}_y,{0}_z", joint.name);
    }
    joints.push('\n');
    let mut frames = [glam::DAffine3::IDENTITY; crate::body::MAX_JOINTS];
    let mut written = vec![0u64; sources.len()];
    let mut missing = vec![0u64; sources.len()];
    let mut buffers: Vec<Vec<u8>> = sources
        .iter()
        .map(|s| vec![0u8; s.format().frame_bytes()])
        .collect();
    for frame in 0..total {
        // Frames of the empty scene have no pose.
        if let Some(gt) = world.ground_truth_pose(0, frame) {
            let _ = write!(poses, "{frame}");
            for v in gt.values() {
                let _ = write!(poses, ",{v:.9}");
            }
            poses.push('\n');
            crate::body::kinematics::forward_kinematics(truth_skeleton, &gt, &mut frames);
            let _ = write!(joints, "{frame}");
            for f in &frames[..truth_skeleton.joints().len()] {
                let p = f.translation;
                let _ = write!(joints, ",{:.6},{:.6},{:.6}", p.x, p.y, p.z);
            }
            joints.push('\n');
        }
        for (c, source) in sources.iter_mut().enumerate() {
            // A source skips dropped frames itself; only take what belongs to this frame set.
            if source.last_frame().is_some_and(|f| f >= frame) {
                continue;
            }
            match source.next_frame(&mut buffers[c]) {
                Ok(meta) => {
                    let seq = meta.sequence;
                    let name = format!("{seq:06}.png");
                    let cam_dir = out.join(source.camera_id());
                    encode_frame(&cam_dir.join(&name), &source.format(), &buffers[c])?;
                    if let Some((file, path)) = raw_files.get_mut(c) {
                        file.write_all(&buffers[c][..meta.bytes_used.min(buffers[c].len())])
                            .map_err(|e| Error::io(&*path, e))?;
                    }
                    let mask_path = gt_dir.join(source.camera_id()).join(&name);
                    let f = source.format();
                    image::GrayImage::from_raw(f.width, f.height, source.last_mask().to_vec())
                        .ok_or_else(|| Error::Unsupported("mask size mismatch".into()))?
                        .save(&mask_path)
                        .map_err(|e| Error::io(&mask_path, std::io::Error::other(e)))?;
                    let _ = writeln!(
                        indexes[c],
                        "{seq},{},{},{},{name}",
                        meta.timestamp_us,
                        meta.bytes_used,
                        u8::from(meta.error_flag)
                    );
                    written[c] += 1;
                    missing[c] += seq.saturating_sub(frame);
                }
                Err(CaptureError::Timeout { .. } | CaptureError::EndOfStream { .. }) => {
                    missing[c] += 1
                }
                Err(e) => return Err(e.into()),
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    for (file, path) in &mut raw_files {
        file.flush().map_err(|e| Error::io(&*path, e))?;
    }
    for (c, s) in sources.iter().enumerate() {
        write(&out.join(s.camera_id()).join(INDEX_FILE), &indexes[c])?;
    }
    write(&gt_dir.join("poses.csv"), &poses)?;
    write(&gt_dir.join("joints.csv"), &joints)?;
    let replay: Vec<String> = rig
        .cameras
        .iter()
        .map(|c| format!("replay:{}", c.id))
        .collect();
    let text = rig_config::rewrite_camera_sources(rig_text, rig_name, &replay)?;
    let rig_file = out.join("rig.toml");
    write(&rig_file, &text)?;
    Ok(RecordSummary {
        frame_sets: total,
        frames_written: written,
        frames_missing: missing,
        rig_file,
    })
}
